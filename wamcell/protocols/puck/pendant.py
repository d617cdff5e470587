"""The safety puck's PEN property (id 43, 32-bit): pendant state (reference §4.6).

Bit layout::

    bits 3i..3i+2, i = 0..4   VELOCITY, TORQUE, VOLTAGE, HEARTBEAT, OTHER: one-hot level
                              (bit 0 SAFE, bit 1 WARNING, bit 2 FAULT)
    bits 16..23               7-segment pattern on the pendant display
    bit 24 / 25               idle light / activate light
    bits 27..26               pressed button: 00 E-stop, 01 Activate, 10 Idle, 11 none

libbarrett throws unless every level field has exactly one bit set; so does :func:`decode_pen`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from types import MappingProxyType
from typing import Final

from wamcell.errors import ProtocolError


class Level(IntEnum):
    SAFE = 1
    WARNING = 2
    FAULT = 4


class Button(IntEnum):
    ESTOP = 0
    ACTIVATE = 1
    IDLE = 2
    NONE = 3


#: display character → 7-segment pattern (libbarrett ``decodeDisplayedCharacter``)
SEVEN_SEGMENT: Final = MappingProxyType({
    "0": 0x3F, "1": 0x06, "2": 0x5B, "3": 0x4F, "4": 0x66, "5": 0x6D, "6": 0x7D, "7": 0x07,
    "A": 0x77, "E": 0x79, "H": 0x76, "L": 0x38,
})
_SEGMENT_CHAR: Final = MappingProxyType({v: k for k, v in SEVEN_SEGMENT.items()})

#: the five level fields, in bit order
FIELDS: Final = ("velocity", "torque", "voltage", "heartbeat", "other")


@dataclass(frozen=True, slots=True)
class PendantState:
    velocity: Level = Level.SAFE
    torque: Level = Level.SAFE
    voltage: Level = Level.SAFE
    heartbeat: Level = Level.SAFE
    other: Level = Level.SAFE
    display: int = SEVEN_SEGMENT["0"]
    idle_light: bool = False
    activate_light: bool = False
    button: Button = Button.NONE

    @property
    def char(self) -> str | None:
        """The displayed character, or ``None`` if the pattern is not a known one."""
        return _SEGMENT_CHAR.get(self.display)

    def __str__(self) -> str:
        levels = " ".join(f"{f}={getattr(self, f).name}" for f in FIELDS)
        lights = "".join(("I" if self.idle_light else "-", "A" if self.activate_light else "-"))
        shown = self.char if self.char is not None else f"0x{self.display:02X}"
        return f"{levels} display={shown!r} lights={lights} button={self.button.name}"


def encode_pen(state: PendantState) -> int:
    """PEN value (non-negative, < 2**28) for ``state``."""
    v = 0
    for i, f in enumerate(FIELDS):
        v |= int(getattr(state, f)) << (3 * i)
    if not 0 <= state.display <= 0xFF:
        raise ProtocolError(f"display pattern {state.display!r} is not one byte")
    v |= state.display << 16
    v |= int(state.idle_light) << 24 | int(state.activate_light) << 25 | int(state.button) << 26
    return v


def decode_pen(value: int) -> PendantState:
    """Decode a PEN value; raises :class:`ProtocolError` if a level field is not one-hot."""
    levels = []
    for i, f in enumerate(FIELDS):
        bits = (value >> (3 * i)) & 0b111
        if bits not in (1, 2, 4):
            raise ProtocolError(f"PEN 0x{value & 0xFFFFFFFF:08X}: {f} field {bits:03b} is not one-hot")
        levels.append(Level(bits))
    return PendantState(
        velocity=levels[0], torque=levels[1], voltage=levels[2], heartbeat=levels[3], other=levels[4],
        display=(value >> 16) & 0xFF,
        idle_light=bool(value >> 24 & 1),
        activate_light=bool(value >> 25 & 1),
        button=Button((value >> 26) & 0b11),
    )
