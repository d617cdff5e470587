"""Random bytes into every parser: only ProtocolError ever escapes, and nothing hangs
(the suite runs under pytest-timeout; hypothesis' deadline bounds each example)."""

from __future__ import annotations

import contextlib
from datetime import timedelta

from hypothesis import given, settings
from hypothesis import strategies as st

from wamcell.errors import ProtocolError
from wamcell.protocols.galil import (
    CommandFramer,
    RawCommand,
    ReplyFramer,
    parse_command,
    parse_expr,
    parse_number,
    parse_numbers,
    parse_tc1,
    split_commands,
)

# bytes biased toward the protocol's own alphabet, so the parsers get deep, not just refused
_alphabet = st.sampled_from(list(b'SPACDTGBMHXZ?=;,:"\'{}[]()@_$^.-+*/ 0123456789\r\n\x12\x16\xff\x80'))
_bytes = st.one_of(st.binary(max_size=200), st.lists(_alphabet, max_size=200).map(bytes))
_FAST = settings(max_examples=300, deadline=timedelta(milliseconds=500))


@_FAST
@given(_bytes, st.integers(1, 16))
def test_command_side_never_raises_foreign_errors(data: bytes, chunk: int) -> None:
    framer = CommandFramer()
    for i in range(0, len(data), chunk):
        for item in framer.feed(data[i : i + chunk]):
            if isinstance(item, RawCommand):
                with contextlib.suppress(ProtocolError):
                    parse_command(item.text)


@_FAST
@given(_bytes, st.integers(1, 16))
def test_reply_side_never_raises(data: bytes, chunk: int) -> None:
    framer = ReplyFramer(max_reply=64)
    whole = ReplyFramer(max_reply=64).feed(data)
    pieces = [item for i in range(0, len(data), chunk) for item in framer.feed(data[i : i + chunk])]
    # chunking never changes what is framed (apart from how unsolicited runs are cut)
    assert [i for i in pieces if type(i).__name__ != "Unsolicited"] == [
        i for i in whole if type(i).__name__ != "Unsolicited"
    ]


@_FAST
@given(st.text(max_size=120))
def test_text_parsers_raise_only_protocol_errors(text: str) -> None:
    for parse in (parse_command, parse_expr, parse_number, parse_numbers, parse_tc1):
        with contextlib.suppress(ProtocolError):
            parse(text)  # type: ignore[operator]
    split_commands(text)
