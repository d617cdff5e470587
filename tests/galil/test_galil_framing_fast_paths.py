"""The framers' bulk paths give the byte-by-byte framing's items and state, bit for bit.

``CommandFramer.feed`` appends runs of ordinary bytes at once and ``ReplyFramer.feed`` takes an
ASCII data reply up to its end at once; the plain forms are the rules one byte at a time
(``CommandFramer._byte`` for each byte, ``ReplyFramer._feed_bytes``). Random streams over the
bytes the rules care about (terminators, quotes, comments, DL, over-long lines and replies,
MSB bytes, echoes), cut into random chunks, must give equal items and equal framers after
every chunk.
"""

from __future__ import annotations

import random

from wamcell.protocols.galil import CommandFramer, Data, RawCommand, ReplyFramer
from wamcell.protocols.galil.framing import CommandItem, ReplyItem

_TOKENS = [b"TPX", b"PA 314500", b"SP 100000", b";", b"\r", b"\n", b"\r\n", b'"', b"'", b" ", b"MG \"a;b\"",
           b"DL", b"\\", b"\x1a", b"x" * 30, b"y" * 79, b"AB", b"\x80\xff", b"?", b":", b"NO c;d"]
_REPLY_TOKENS = [b":", b"?", b" 0000314500", b"\r\n", b"\r", b"\n", b"a:b", b"\xc1\xc2", b"x" * 40, b"1.0"]


def _stream(rng: random.Random, tokens: list[bytes]) -> bytes:
    return b"".join(rng.choice(tokens) for _ in range(rng.randint(1, 60)))


def _chunks(rng: random.Random, data: bytes) -> list[bytes]:
    out, i = [], 0
    while i < len(data):
        j = i + rng.choice([1, 2, 3, 7, 16, 4096])
        out.append(data[i:j])
        i = j
    return out


def _plain_commands(framer: CommandFramer, data: bytes) -> list[CommandItem]:
    items: list[CommandItem] = []
    for byte in data:
        framer._byte(byte, items)
    return items


def test_command_framer_bulk_runs_are_the_bytes_one_by_one() -> None:
    rng = random.Random(31)
    bulk_runs = 0
    for case in range(3000):
        max_line = rng.choice([80, 80, 10, 3])
        fast, plain = CommandFramer(max_line=max_line), CommandFramer(max_line=max_line)
        for chunk in _chunks(rng, _stream(rng, _TOKENS)):
            got, want = fast.feed(chunk), _plain_commands(plain, chunk)
            assert got == want and fast == plain, (case, chunk)
            bulk_runs += len(chunk) > 1
    assert bulk_runs > 1000


def test_reply_framer_bulk_data_is_the_bytes_one_by_one() -> None:
    rng = random.Random(32)
    for case in range(3000):
        max_reply = rng.choice([4096, 4096, 50, 8, 1])
        fast, plain = ReplyFramer(max_reply=max_reply), ReplyFramer(max_reply=max_reply)
        for chunk in _chunks(rng, _stream(rng, _REPLY_TOKENS)):
            if rng.random() < 0.05:  # an echo expected (serial with EO1): byte by byte
                fast.expect_echo(chunk[:3])
                plain.expect_echo(chunk[:3])
            got: list[ReplyItem] = fast.feed(chunk)
            want = plain._feed_bytes(chunk)
            assert got == want and fast == plain, (case, chunk)


def test_a_cycles_reply_is_one_bulk_step() -> None:
    framer = ReplyFramer()
    calls = []
    original = framer._byte

    def counted(byte: int) -> ReplyItem | None:
        calls.append(byte)
        return original(byte)

    framer._byte = counted  # type: ignore[method-assign]
    items = framer.feed(b" 0000314500\r\n::")
    assert [type(i).__name__ for i in items] == ["Data", "Ok"] and items[0].text == " 0000314500"  # type: ignore[union-attr]
    assert len(calls) == 3  # the data's first byte, its final ':', and the second ':'


#: whole chunks a host or a controller sends again and again, and pieces that leave a framer
#: mid-command (so that the memo is asked in every state, at rest and not)
_LINES = [b"TPX;PA 314500\r", b"TPX;PA 314501\r", b"TP\r", b"\r", b"\n", b"TPX;", b"PA 3", b"14500\r",
          b'MG "a;b"\r', b"'c;d\r", b"DL\r", b"\\\r", b"y" * 90 + b"\r", b"SP 100000;AC 2;\r\n"]
_REPLY_LINES = [b" 0000314500\r\n::", b" 0000314501\r\n::", b":", b"?", b" 12", b"\r\n:", b"\xc1:",
                b"\r", b"x" * 60 + b"\r\n:"]


def test_command_framer_memo_is_the_bytes_one_by_one() -> None:
    rng = random.Random(33)
    hits = 0
    for case in range(300):
        max_line = rng.choice([80, 80, 10])
        fast, plain = CommandFramer(max_line=max_line), CommandFramer(max_line=max_line)
        for _ in range(rng.randint(1, 80)):
            chunk = rng.choice(_LINES)
            hits += fast._at_rest() and (chunk, fast._after_cr) in fast._memo
            got, want = fast.feed(chunk), _plain_commands(plain, chunk)
            assert got == want and fast == plain, (case, chunk)
            got.clear()  # a caller's list is its own: the memo keeps its items
    assert hits > 1500


def test_reply_framer_memo_is_the_bytes_one_by_one() -> None:
    rng = random.Random(34)
    hits = 0
    for case in range(300):
        max_reply = rng.choice([4096, 4096, 50])
        fast, plain = ReplyFramer(max_reply=max_reply), ReplyFramer(max_reply=max_reply)
        for _ in range(rng.randint(1, 80)):
            chunk = rng.choice(_REPLY_LINES)
            if rng.random() < 0.05:  # an echo expected: never from the memo
                fast.expect_echo(chunk[:3])
                plain.expect_echo(chunk[:3])
            hits += not (fast._in_data or fast._data or fast._echo) and chunk in fast._memo
            got, want = fast.feed(chunk), plain._feed_bytes(chunk)
            assert got == want and fast == plain, (case, chunk)
            got.clear()
    assert hits > 3000


def test_the_framers_memos_are_bounded() -> None:
    from wamcell.protocols.galil.framing import MEMO_CHUNKS

    commands, replies = CommandFramer(), ReplyFramer()
    for k in range(MEMO_CHUNKS + 10):
        assert commands.feed(b"PA %d\r" % k)[0] == RawCommand(f"PA {k}")
        assert replies.feed(b" %d\r\n:" % k)[0] == Data(f" {k}")
        assert len(commands._memo) <= MEMO_CHUNKS and len(replies._memo) <= MEMO_CHUNKS
    assert repr(commands) == repr(CommandFramer(_after_cr=True))  # the memo is not state
