"""The socketcand ASCII protocol: pure codec (STYLE 1) shared by server and tests.

socketcand (linux-can/socketcand) exposes a CAN bus over TCP as ``< ... >`` elements. The
subset python-can's ``socketcand`` client uses, server replies first::

    S: < hi >                        on connect (must arrive alone: the client reads it with
    C: < open can0 >                 one recv() and compares the whole string)
    S: < ok >                        ... or < error ... > for another channel
    C: < rawmode >
    S: < ok >                        from now on the server streams every bus frame:
    S: < frame 123 1700000000.123456 DEADBEEF >   id %03X, time s.us, data %02X..., " >"
    C: < send 123 4 de ad be ef >    id hex, DLC hex, bytes hex (python-can writes "%x")
    S: < error 040 1.000000 >        a CAN error frame: error class bits (linux/can/error.h)
    C: < echo >  ->  S: < echo >     liveness check, any state

Two quirks of python-can's client drive the exact text: an empty data field must still be
followed by its separator (``< frame 123 1.000000  >``, as socketcand prints it), because the
client splits on single spaces and indexes field 2; and ``< error ... >`` with a non-hex
first field makes the client's ``recv`` raise, so replies to garbage are only ever sent to
the client that sent it.

Only classic 11-bit frames are carried (the WAM's bus, puck reference §1.1).
"""

from __future__ import annotations

from dataclasses import dataclass

from wamcell.errors import ProtocolError
from wamcell.protocols.frame import MAX_DLC, CanFrame

HI = b"< hi >"
OK = b"< ok >"
ECHO = b"< echo >"
#: longest element accepted from a client, bytes (``< send 7FF 8`` + 8 bytes is ~40)
MAX_ELEMENT = 256


def format_frame(frame: CanFrame) -> bytes:
    """Server -> client frame element, exactly as socketcand prints it."""
    sec = int(frame.timestamp)
    usec = round((frame.timestamp - sec) * 1e6)
    if usec >= 1_000_000:  # rounding carried into the next second
        sec, usec = sec + 1, usec - 1_000_000
    return f"< frame {frame.can_id:03X} {sec}.{usec:06d} {frame.data.hex().upper()} >".encode("ascii")


def format_error_frame(error_class: int, timestamp: float) -> bytes:
    """Server -> client CAN error frame element; ``error_class`` as in linux/can/error.h."""
    return f"< error {error_class:03X} {timestamp:.6f} >".encode("ascii")


def format_error(text: str) -> bytes:
    """Server -> client protocol error reply (only to the client at fault)."""
    clean = text.replace("<", "(").replace(">", ")")
    return f"< error {clean} >".encode("ascii", "replace")


def format_send(frame: CanFrame) -> bytes:
    """Client -> server send element, as python-can writes it (bytes as ``%x``)."""
    data = " ".join(f"{b:x}" for b in frame.data)
    return f"< send {frame.can_id:03X} {frame.dlc:X} {data} >".encode("ascii")


@dataclass(frozen=True, slots=True)
class Command:
    """One client element: ``verb`` (``open``, ``rawmode``, ``send``, ...) and its arguments."""

    verb: str
    args: tuple[str, ...] = ()


def parse_element(element: bytes) -> Command:
    """Parse one ``< verb arg ... >`` element (the framer's output). Raises ``ProtocolError``."""
    try:
        text = element.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"element {element[:40]!r} is not ASCII") from None
    if not (text.startswith("<") and text.endswith(">")):
        raise ProtocolError(f"element {text[:40]!r} is not '< ... >'")
    words = text[1:-1].split()
    if not words:
        raise ProtocolError("empty element '< >'")
    return Command(words[0], tuple(words[1:]))


def parse_send(args: tuple[str, ...]) -> CanFrame:
    """The frame of ``< send ID DLC B0 .. Bn >``. Raises ``ProtocolError`` saying what is wrong."""
    if len(args) < 2:
        raise ProtocolError(f"send needs ID and DLC, got {' '.join(args)!r}")
    ident, dlc_text, data = args[0], args[1], args[2:]
    if len(ident) > 3:
        raise ProtocolError(f"send id {ident!r}: extended ids are not carried on this bus")
    try:
        can_id, dlc = int(ident, 16), int(dlc_text, 16)
    except ValueError:
        raise ProtocolError(f"send id {ident!r} / dlc {dlc_text!r} are not hexadecimal") from None
    if not 0 <= dlc <= MAX_DLC:
        raise ProtocolError(f"send dlc {dlc} is outside 0..8")
    if len(data) != dlc:
        raise ProtocolError(f"send dlc {dlc} but {len(data)} data bytes")
    try:
        payload = bytes(int(b, 16) for b in data if len(b) <= 2)
    except ValueError:
        raise ProtocolError(f"send data {' '.join(data)!r} is not hexadecimal bytes") from None
    if len(payload) != dlc:
        raise ProtocolError(f"send data {' '.join(data)!r}: each byte is 1-2 hex digits")
    return CanFrame(can_id, payload)


class ElementFramer:
    """Incremental splitter of a client's byte stream into ``< ... >`` elements (STYLE 2).

    ``feed(data)`` returns a list whose items are whole elements (``bytes``) or
    ``ProtocolError`` values for garbage, in stream order: text outside elements (other
    than whitespace), an element interrupted by a new ``<``, or one longer than
    ``MAX_ELEMENT``. Never raises; a partial element waits for the next ``feed``.
    """

    def __init__(self, max_element: int = MAX_ELEMENT) -> None:
        self.max_element = max_element
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes | ProtocolError]:
        self._buf += data
        out: list[bytes | ProtocolError] = []
        while self._buf:
            start = self._buf.find(b"<")
            junk = bytes(self._buf if start < 0 else self._buf[:start])
            if junk.strip():
                out.append(ProtocolError(f"garbage outside < >: {junk[:40]!r}"))
            if start < 0:
                self._buf.clear()
                break
            del self._buf[:start]
            end = self._buf.find(b">")
            nxt = self._buf.find(b"<", 1)
            if nxt >= 0 and (end < 0 or nxt < end):
                out.append(ProtocolError(f"unterminated element {bytes(self._buf[:nxt])[:40]!r}"))
                del self._buf[:nxt]
                continue
            if end < 0:
                if len(self._buf) > self.max_element:
                    out.append(ProtocolError(f"element longer than {self.max_element} bytes"))
                    self._buf.clear()
                break
            if end + 1 > self.max_element:
                out.append(ProtocolError(f"element longer than {self.max_element} bytes"))
            else:
                out.append(bytes(self._buf[: end + 1]))
            del self._buf[: end + 1]
        return out
