"""Incremental framing of the DMC byte streams, both directions (STYLE 2).

* :class:`CommandFramer` (device side) turns host bytes into command texts **as they
  arrive**: ``;`` (outside quotes) ends a command exactly as CR does -- "a semicolon or
  <return> is used to terminate the instruction for processing by the command interpreter"
  (DMC-3425 and DMC-13x8 user manuals, ch. 5 "Command Basics") -- so ``TPA;`` is executed and
  answered without any CR. Every terminator ends one command, so a CR right after ``;`` ends
  an *empty* command, which the controller answers ``:`` (ref §1.2 "empty line -> :"); hence
  ``TPA;\r`` gives `` 0\r\n::`` (one ``:`` more than ``TPA\r``). An LF right after a CR is
  ignored; a bare LF also ends a command (lenient, for ``nc`` and terminals). A command whose
  text starts with ``'`` is a comment that runs to the end of the line (``;`` inside it does
  not end it). A command longer than ``max_line`` characters (ref §1.1: 80; the limit is per
  command, since each ``;`` empties the input buffer) is discarded up to the end of its line
  and reported as one :class:`LineOverflow`, which the device answers with ``?`` and TC 5.
  ``DL`` switches the framer to download mode: the bytes up to ``\\`` or ^Z (and the CR LF
  ending that line) are the program text, reported with the DL as one :class:`Download` (the
  device answers it then; it has no program memory, see its README).
* :class:`ReplyFramer` (host side) turns controller bytes into :class:`Ok` (``:``),
  :class:`Data` (``data\\r\\n:``), :class:`Error` (bare ``?``), :class:`Unsolicited` (bytes with
  the MSB set, CW1, ref §2.4) and :class:`Malformed` (a reply too long to be one).

Both accept any bytes in any chunking and never raise; text is decoded as latin-1 so that
every byte survives to the parser, which rejects what is not printable ASCII.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Final, TypeAlias

CR: Final = 0x0D
LF: Final = 0x0A
SEMICOLON: Final = 0x3B
QUOTE: Final = 0x22
APOSTROPHE: Final = 0x27
BACKSLASH: Final = 0x5C
CTRL_Z: Final = 0x1A
MAX_LINE: Final = 80
MAX_REPLY: Final = 4096
#: a run of host bytes that none of the command framer's rules looks at one by one
_ORDINARY: Final = re.compile(rb"[^\r\n;\"']+")
#: chunks a framer remembers the items of (the :meth:`CommandFramer.feed` and
#: :meth:`ReplyFramer.feed` memo; emptied when full)
MEMO_CHUNKS: Final = 4096


@dataclass(frozen=True, slots=True)
class RawCommand:
    """One command's text, exactly as received between terminators."""

    text: str


@dataclass(frozen=True, slots=True)
class LineOverflow:
    """A command longer than the input buffer; ``length`` bytes were discarded."""

    length: int


@dataclass(frozen=True, slots=True)
class Download:
    """A ``DL`` command (``command``, its text) and the program text after it, up to (not
    including) ``\\`` or ^Z: ``length`` bytes, ``lines`` of them not blank (not kept)."""

    command: str
    length: int
    lines: int


CommandItem: TypeAlias = RawCommand | LineOverflow | Download


def _starts_download(text: str) -> bool:
    return text.lstrip(" \t").startswith("DL")


@dataclass
class CommandFramer:
    """Device side: ``feed(bytes)`` returns the whole commands completed by those bytes."""

    max_line: int = MAX_LINE
    _line: bytearray = field(default_factory=bytearray)
    _dropped: int = 0  # bytes of an over-long command discarded so far
    _after_cr: bool = False
    _quoted: bool = False
    _comment: bool = False
    _download: bool = False
    _dl_length: int = 0
    _dl_lines: int = 0
    _dl_text: bool = False
    _dl_command: str = ""
    _after_download: bool = False  # the CR (LF) ending the line of the closing backslash
    #: chunk (fed at rest, after a CR or not) -> its items and whether it ends after a CR,
    #: for chunks that leave the framer at rest again
    _memo: dict[tuple[bytes, bool], tuple[tuple[CommandItem, ...], bool]] = field(
        default_factory=dict, repr=False, compare=False)

    def _at_rest(self) -> bool:
        """No command begun, none being discarded, no download: the state is ``_after_cr`` alone."""
        return not (self._line or self._dropped or self._quoted or self._comment or self._download
                    or self._after_download or self._dl_length)

    def feed(self, data: bytes) -> list[CommandItem]:
        """The commands completed by ``data``.

        At rest (:meth:`_at_rest`) the items of a chunk and the state after it depend on the
        chunk and ``_after_cr`` alone, so a chunk that leaves the framer at rest again is
        framed once and remembered (the host sends the same ``TPX;PA n`` line again and
        again); other chunks are framed by :meth:`_feed` every time."""
        if not self._at_rest():
            return self._feed(data)
        key = (bytes(data), self._after_cr)
        hit = self._memo.get(key)
        if hit is not None:
            self._after_cr = hit[1]
            return list(hit[0])
        items = self._feed(data)
        if self._at_rest():
            if len(self._memo) >= MEMO_CHUNKS:
                self._memo.clear()
            self._memo[key] = (tuple(items), self._after_cr)
        return items

    def _feed(self, data: bytes) -> list[CommandItem]:
        """:meth:`feed` byte by byte. A run of ordinary bytes (no terminator, quote or
        apostrophe) that fits the command is appended at once -- what the bytes one by one do
        then -- and everything else goes through :meth:`_byte`."""
        items: list[CommandItem] = []
        i, n = 0, len(data)
        while i < n:
            if not (self._download or self._after_download or self._dropped):
                run = _ORDINARY.match(data, i)
                if run is not None and run.end() - i <= self.max_line - len(self._line):
                    self._line += data[i:run.end()]
                    self._after_cr = False
                    i = run.end()
                    continue
            self._byte(data[i], items)
            i += 1
        return items

    def _byte(self, byte: int, items: list[CommandItem]) -> None:
        """One byte of :meth:`feed` (the framing's rules)."""
        if self._download:
            self._download_byte(byte, items)
            return
        if self._after_download:
            self._after_download = False
            if byte in (CR, LF):
                self._after_cr = byte == CR
                return
        if byte == LF and self._after_cr:
            self._after_cr = False
            return
        self._after_cr = byte == CR
        if byte in (CR, LF):
            self._end(items, line_end=True)
        elif self._dropped:
            self._dropped += 1
        elif byte == SEMICOLON and not self._quoted and not self._comment:
            self._end(items, line_end=False)
        elif len(self._line) >= self.max_line:
            self._dropped = len(self._line) + 1
            self._line.clear()
        else:
            if byte == QUOTE and not self._comment:
                self._quoted = not self._quoted
            elif byte == APOSTROPHE and not self._quoted and not self._line.strip(b" \t"):
                self._comment = True
            self._line.append(byte)

    def _end(self, items: list[CommandItem], *, line_end: bool) -> None:
        self._quoted = self._comment = False
        if self._dropped:
            if line_end:
                items.append(LineOverflow(self._dropped))
                self._dropped = 0
            else:
                self._dropped += 1
            return
        text = self._line.decode("latin-1")
        self._line.clear()
        if _starts_download(text):
            self._download = True  # DL is answered at the end of its download
            self._dl_command = text
        else:
            items.append(RawCommand(text))

    def _download_byte(self, byte: int, items: list[CommandItem]) -> None:
        """Count the program text (it is not kept: there is no program memory)."""
        if byte in (BACKSLASH, CTRL_Z):
            lines = self._dl_lines + (1 if self._dl_text else 0)
            items.append(Download(self._dl_command, self._dl_length, lines))
            self._download = False
            self._dl_length = self._dl_lines = 0
            self._dl_text = self._after_cr = False
            self._after_download = True
            return
        self._dl_length += 1
        if byte in (CR, LF):
            self._dl_lines += 1 if self._dl_text else 0
            self._dl_text = False
        elif byte not in (0x20, 0x09):
            self._dl_text = True

    @property
    def pending(self) -> int:
        """Bytes of an unfinished command held (or being discarded, or downloaded)."""
        return len(self._line) + self._dropped + self._dl_length


@dataclass(frozen=True, slots=True)
class Ok:
    """``:`` -- accepted, no data."""


@dataclass(frozen=True, slots=True)
class Error:
    """``?`` -- rejected; ask ``TC1`` why."""


@dataclass(frozen=True, slots=True)
class Data:
    """Accepted with data: the text before the final CR LF (inner CR LFs kept).

    ``newline=False`` is ``MG ... {N}`` (no CR LF before the ``:``); the host framer cannot
    tell where such text ends, so it reads it as part of the next data reply, as gclib does.
    """

    text: str
    newline: bool = True


@dataclass(frozen=True, slots=True)
class Unsolicited:
    """Bytes the controller sent on its own with the MSB set (CW1); MSB removed, unframed."""

    data: bytes


@dataclass(frozen=True, slots=True)
class Malformed:
    """Bytes that cannot be a reply (a data reply over ``max_reply`` bytes); dropped."""

    data: bytes
    reason: str


Reply: TypeAlias = Ok | Error | Data
ReplyItem: TypeAlias = Ok | Error | Data | Unsolicited | Malformed

OK: Final = Ok()
ERROR: Final = Error()


def encode_reply(reply: Reply) -> bytes:
    """The device's bytes for one command's reply (ref §1.2)."""
    if isinstance(reply, Ok):
        return b":"
    if isinstance(reply, Error):
        return b"?"
    return reply.text.encode("latin-1") + (b"\r\n:" if reply.newline else b":")


def encode_unsolicited(text: str) -> bytes:
    """Unsolicited output with CW1: every character with its MSB set (ref §2.4)."""
    return bytes(b | 0x80 for b in text.encode("latin-1"))


@dataclass
class ReplyFramer:
    """Host side: ``feed(bytes)`` returns the replies completed by those bytes.

    An item starts with ``:`` (Ok), ``?`` (Error) or anything else (data up to ``\\r\\n:``).
    A stray LF between replies is skipped. ``?`` first is always an error: a controller never
    starts data with ``?`` (it refuses ``?`` in MG strings, TC 54). Call :meth:`expect_echo`
    with the bytes just written when the link echoes them (serial with EO1): they are skipped
    while they match, and the expectation is dropped at the first byte that does not.
    """

    max_reply: int = MAX_REPLY
    _data: bytearray = field(default_factory=bytearray)
    _in_data: bool = False
    _echo: bytearray = field(default_factory=bytearray)
    #: chunk fed at rest -> its items, for chunks that leave the framer at rest again
    _memo: dict[bytes, tuple[ReplyItem, ...]] = field(default_factory=dict, repr=False, compare=False)

    def expect_echo(self, sent: bytes) -> None:
        self._echo.extend(sent)

    def feed(self, data: bytes) -> list[ReplyItem]:
        """The replies completed by ``data``. At rest (no data reply begun, no echo expected)
        the items depend on the chunk alone, so a chunk that leaves the framer at rest again
        is framed once and remembered (a standing sled's ``TPX;PA`` reply repeats every
        cycle); other chunks are framed by :meth:`_feed` every time."""
        if self._in_data or self._data or self._echo:
            return self._feed(data)
        key = bytes(data)
        hit = self._memo.get(key)
        if hit is not None:
            return list(hit)
        items = self._feed(data)
        if not (self._in_data or self._data or self._echo):
            if len(self._memo) >= MEMO_CHUNKS:
                self._memo.clear()
            self._memo[key] = tuple(items)
        return items

    def _feed(self, data: bytes) -> list[ReplyItem]:
        """:meth:`feed` without the memo. With no echo expected and no unsolicited byte (all
        of it ASCII: every reply of a cycle) a data reply is taken up to the ``:`` after its
        CR LF at once (:meth:`_feed_ascii`); otherwise byte by byte."""
        if self._echo or not data.isascii():
            return self._feed_bytes(data)
        return self._feed_ascii(data)

    def _feed_ascii(self, data: bytes) -> list[ReplyItem]:
        """:meth:`_feed_bytes` of ASCII bytes with no echo: the same items and state. A data
        run that would pass ``max_reply`` goes byte by byte (it reports the overflow)."""
        items: list[ReplyItem] = []
        i, n = 0, len(data)
        while i < n:
            if not self._in_data:  # ':', '?', a stray LF, or the first byte of data
                item = self._byte(data[i])
                if item is not None:
                    items.append(item)
                i += 1
                continue
            end = self._data_end(data, i)
            stop = n if end < 0 else end
            if len(self._data) + (stop - i) > self.max_reply:
                return items + self._feed_bytes(data[i:])
            self._data += data[i:stop]
            if end < 0:
                break
            done = self._byte(data[end])  # the ':' after CR LF: the data reply
            assert done is not None
            items.append(done)
            i = end + 1
        return items

    def _data_end(self, data: bytes, i: int) -> int:
        """Where in ``data`` (from ``i``, inside a data reply) the ``:`` that ends it is: the
        first one with CR LF before it (counting the bytes already held); -1 if none."""
        k = data.find(b":", i)
        while k >= 0:
            if k - i >= 2:
                ends = data[k - 2:k] == b"\r\n"
            elif k - i == 1:
                ends = data[i] == LF and self._data.endswith(b"\r")
            else:
                ends = self._data.endswith(b"\r\n")
            if ends:
                return k
            k = data.find(b":", k + 1)
        return -1

    def _feed_bytes(self, data: bytes) -> list[ReplyItem]:
        items: list[ReplyItem] = []
        unsolicited = bytearray()
        for byte in data:
            if self._echo:
                if byte == self._echo[0]:
                    del self._echo[0]
                    continue
                self._echo.clear()
            if byte & 0x80:
                unsolicited.append(byte & 0x7F)
                continue
            if unsolicited:
                items.append(Unsolicited(bytes(unsolicited)))
                unsolicited.clear()
            item = self._byte(byte)
            if item is not None:
                items.append(item)
        if unsolicited:
            items.append(Unsolicited(bytes(unsolicited)))
        return items

    def _byte(self, byte: int) -> ReplyItem | None:
        if not self._in_data:
            if byte == 0x3A:  # ':'
                return OK
            if byte == 0x3F:  # '?'
                return ERROR
            if byte == LF:
                return None
            self._in_data = True
        if byte == 0x3A and self._data.endswith(b"\r\n"):
            text = bytes(self._data[:-2]).decode("latin-1")
            self._reset()
            return Data(text)
        self._data.append(byte)
        if len(self._data) > self.max_reply:
            dropped = bytes(self._data)
            self._reset()
            return Malformed(dropped, f"reply longer than {self.max_reply} bytes without CR LF :")
        return None

    def _reset(self) -> None:
        self._data.clear()
        self._in_data = False

    @property
    def pending(self) -> bytes:
        """Bytes of an unfinished data reply."""
        return bytes(self._data)
