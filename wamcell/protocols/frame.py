"""The CAN frame value shared by codecs and links.

Only classic CAN with 11-bit identifiers is used by the WAM (puck reference §1.1): no
remote frames, no extended ids, no CAN-FD.
"""

from __future__ import annotations

from dataclasses import dataclass

from wamcell.errors import ProtocolError

MAX_STD_ID = 0x7FF
MAX_DLC = 8


@dataclass(frozen=True, slots=True)
class CanFrame:
    """One CAN frame: 11-bit ``can_id``, 0..8 data bytes, receive/send ``timestamp`` (s).

    ``timestamp`` is metadata: it does not take part in equality, so a frame built by a
    codec compares equal to the same frame received from a link.
    """

    can_id: int
    data: bytes = b""
    timestamp: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.can_id, int) or not 0 <= self.can_id <= MAX_STD_ID:
            raise ProtocolError(f"CAN id {self.can_id!r} is not an 11-bit id (0..0x7FF)")
        data: object = self.data
        if isinstance(data, bytearray | memoryview):
            object.__setattr__(self, "data", bytes(data))
        elif not isinstance(data, bytes):
            raise ProtocolError(f"CAN data must be bytes, got {type(data).__name__}")
        if len(self.data) > MAX_DLC:
            raise ProtocolError(f"CAN data has {len(self.data)} bytes; classic CAN allows 8")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CanFrame):
            return NotImplemented
        return self.can_id == other.can_id and self.data == other.data

    def __hash__(self) -> int:
        return hash((self.can_id, self.data))

    def restamped(self, t: float) -> CanFrame:
        """``CanFrame(self.can_id, self.data, t)`` -- the same frame with timestamp ``t`` (s),
        e.g. as a bus delivers it -- without re-running the checks this frame already passed
        (its fields are frozen). A subclass's frame goes through the constructor (a plain
        CanFrame, as that call makes)."""
        if type(self) is not CanFrame:
            return CanFrame(self.can_id, self.data, t)
        return checked_frame(self.can_id, self.data, t)

    @property
    def dlc(self) -> int:
        return len(self.data)

    def __str__(self) -> str:
        """cansend form, e.g. ``401#AA0004002000C004``."""
        return f"{self.can_id:03X}#{self.data.hex().upper()}"

    @classmethod
    def parse(cls, text: str) -> CanFrame:
        """Parse cansend form ``ID#DATA`` (hex, DATA may be empty, ``.`` separators allowed).

        Raises :class:`ProtocolError` naming what is wrong.
        """
        text = text.strip()
        ident, sep, payload = text.partition("#")
        if not sep:
            raise ProtocolError(f"{text!r}: expected ID#DATA (e.g. 404#30)")
        try:
            can_id = int(ident, 16)
        except ValueError:
            raise ProtocolError(f"{text!r}: CAN id {ident!r} is not hexadecimal") from None
        if len(ident) > 3:
            raise ProtocolError(f"{text!r}: extended ids are not used by the WAM (got {ident!r})")
        payload = payload.replace(".", "")
        if payload.upper().startswith("R"):
            raise ProtocolError(f"{text!r}: remote frames are not used by the WAM")
        if len(payload) % 2:
            raise ProtocolError(f"{text!r}: data {payload!r} has an odd number of hex digits")
        try:
            data = bytes.fromhex(payload)
        except ValueError:
            raise ProtocolError(f"{text!r}: data {payload!r} is not hexadecimal") from None
        return cls(can_id, data)


#: the fields' slot setters: a frame made by :func:`checked_frame` is filled through them
#: (what the frozen dataclass's ``__init__`` does through ``object.__setattr__``, cheaper)
_SET_ID = CanFrame.__dict__["can_id"].__set__
_SET_DATA = CanFrame.__dict__["data"].__set__
_SET_TIMESTAMP = CanFrame.__dict__["timestamp"].__set__
_new = object.__new__


def checked_frame(can_id: int, data: bytes, timestamp: float = 0.0) -> CanFrame:
    """``CanFrame(can_id, data, timestamp)`` from fields the caller has checked already: an
    ``int`` id 0..0x7FF and ``bytes`` of at most 8 (a codec's builder from its own tables and
    checks, a frame restamped). The same frame, without running the checks again (~0.8 µs
    instead of ~2.2 µs here; the puck bus builds ~11 frames per arm per 2 ms cycle)."""
    out: CanFrame = _new(CanFrame)
    _SET_ID(out, can_id)
    _SET_DATA(out, data)
    _SET_TIMESTAMP(out, timestamp)
    return out
