"""Enumerated property values: STAT, ROLE, motor MODE, safety MODE (reference §4.1, §2.4)."""

from __future__ import annotations

from enum import IntEnum, IntFlag
from typing import Final

from wamcell.errors import ProtocolError


class Stat(IntEnum):
    """STAT (id 5). libbarrett accepts only RESET and READY (reference §7.8)."""

    RESET = 0   #: monitor firmware (after power-up or E-stop)
    ERR = 1
    READY = 2   #: main firmware running


class Role(IntEnum):
    """ROLE & 0x1F: the puck's hardware role."""

    TATER = 0
    GIMBALS = 1
    SAFETY = 2
    WRAPTOR = 3
    TRIGGER = 4
    BHAND = 5
    FORCE = 6


ROLE_MASK: Final = 0x1F


class RoleOption(IntFlag):
    """ROLE upper-byte option bits (libbarrett puck.h ``RoleOption``)."""

    MAGENC_SERIAL = 0x0100  #: absolute magnetic encoder on serial
    MAGENC_HALL = 0x0200
    MAGENC_ENCODER = 0x0400
    STRAIN = 0x0800         #: fingertip torque strain gauge
    TACT = 0x1000           #: tactile array
    IMU = 0x2000
    OPTICAL = 0x4000        #: optical joint encoder -> 6-byte combined position replies


class MotorMode(IntEnum):
    """Motor puck MODE (id 8)."""

    IDLE = 0
    DUTY = 1
    TORQUE = 2
    PID = 3
    VELOCITY = 4
    TRAPEZOIDAL = 5


class SafetyMode(IntEnum):
    """Safety puck MODE (id 8). libbarrett throws on any other value."""

    ESTOP = 0
    IDLE = 1     #: "Shift-Idle"
    ACTIVE = 2   #: "Shift-Activate"


def safety_mode(value: int) -> SafetyMode:
    """Validate a safety MODE reply value; raises :class:`ProtocolError` outside 0..2."""
    try:
        return SafetyMode(value)
    except ValueError:
        raise ProtocolError(f"safety MODE {value} is not ESTOP(0), IDLE(1) or ACTIVE(2)") from None


def stat(value: int) -> Stat:
    """Validate a STAT value as libbarrett does: only 0 (RESET) and 2 (READY) are usable."""
    if value not in (Stat.RESET, Stat.READY):
        raise ProtocolError(f"bad STAT value {value} (expected 0 RESET or 2 READY)")
    return Stat(value)
