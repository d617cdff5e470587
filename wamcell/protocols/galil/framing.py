"""Incremental framing of the DMC byte streams, both directions (STYLE 2).

* :class:`CommandFramer` (device side) turns host bytes into command texts. A line ends at
  CR; an LF right after a CR is ignored; a bare LF also ends a line (a lenient choice so that
  ``nc`` and terminals that send LF work; ref §1.1 says accept CR and CRLF). Lines are split
  at ``;`` by :func:`~wamcell.protocols.galil.grammar.split_commands`. A line longer than
  ``max_line`` characters (ref §1.1: 80) is discarded up to its terminator and reported as one
  :class:`LineOverflow`, which the device answers with ``?`` and TC 5.
* :class:`ReplyFramer` (host side) turns controller bytes into :class:`Ok` (``:``),
  :class:`Data` (``data\\r\\n:``), :class:`Error` (bare ``?``), :class:`Unsolicited` (bytes with
  the MSB set, CW1, ref §2.4) and :class:`Malformed` (a reply too long to be one).

Both accept any bytes in any chunking and never raise; text is decoded as latin-1 so that
every byte survives to the parser, which rejects what is not printable ASCII.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, TypeAlias

from wamcell.protocols.galil.grammar import split_commands

CR: Final = 0x0D
LF: Final = 0x0A
MAX_LINE: Final = 80
MAX_REPLY: Final = 4096


@dataclass(frozen=True, slots=True)
class RawCommand:
    """One command's text, exactly as received between separators."""

    text: str


@dataclass(frozen=True, slots=True)
class LineOverflow:
    """A line longer than the input buffer; ``length`` bytes were discarded."""

    length: int


CommandItem: TypeAlias = RawCommand | LineOverflow


@dataclass
class CommandFramer:
    """Device side: ``feed(bytes)`` returns the whole commands completed by those bytes."""

    max_line: int = MAX_LINE
    _line: bytearray = field(default_factory=bytearray)
    _dropped: int = 0  # bytes of an over-long line discarded so far
    _after_cr: bool = False

    def feed(self, data: bytes) -> list[CommandItem]:
        items: list[CommandItem] = []
        for byte in data:
            if byte == LF and self._after_cr:
                self._after_cr = False
                continue
            self._after_cr = byte == CR
            if byte in (CR, LF):
                items.extend(self._end_line())
            elif self._dropped:
                self._dropped += 1
            elif len(self._line) >= self.max_line:
                self._dropped = len(self._line) + 1
                self._line.clear()
            else:
                self._line.append(byte)
        return items

    def _end_line(self) -> list[CommandItem]:
        if self._dropped:
            overflow = LineOverflow(self._dropped)
            self._dropped = 0
            return [overflow]
        text = self._line.decode("latin-1")
        self._line.clear()
        return [RawCommand(t) for t in split_commands(text)]

    @property
    def pending(self) -> int:
        """Bytes of an unfinished line held (or being discarded)."""
        return len(self._line) + self._dropped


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

    def expect_echo(self, sent: bytes) -> None:
        self._echo.extend(sent)

    def feed(self, data: bytes) -> list[ReplyItem]:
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
