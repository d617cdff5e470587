"""Packed 22-bit positions and packed 14-bit torques (reference §3.1, §3.2).

Position reply, puck n → group 3 (``0x403 | n << 5``), DLC 3 (or 6 with a secondary encoder)::

    byte 0   [1 0 b21..b16]   bit 7 = 1 for btclient/owd/sawBarrett, bit 6 = 0 (open
                               question §8.1; the host ignores both bits, like libbarrett)
    byte 1   [b15..b8]
    byte 2   [b7..b0]         22-bit two's complement, big-endian
    bytes 3-5                  the secondary (joint) encoder, same format

Packed torques, host → group 1 (pucks 1-4) or 2 (pucks 5-7), DLC 8::

    byte 0   T | 0x80 = 0xAA  (T = 42 on modern firmware)
    bytes 1-7                  four 14-bit two's-complement slots, big-endian, back to back:
                               slot 1 = bits 55..42, slot 2 = 41..28, slot 3 = 27..14, 4 = 13..0

The host clamps each torque to [-8191, 8191] and floors it (libbarrett ``sendPackedTorques``);
unused slots are 0. A puck takes the slot named by its PIDX property (1..4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from wamcell.errors import ProtocolError
from wamcell.protocols.frame import CanFrame, checked_frame
from wamcell.protocols.puck.ids import FROM_MASK, GROUP_FLAG, MAX_NODE, Group

POSITION_BITS: Final = 22
POSITION_MIN: Final = -(1 << 21)
POSITION_MAX: Final = (1 << 21) - 1
_P_MASK: Final = (1 << 22) - 1
_P_SIGN: Final = 1 << 21
#: bits 7..6 of byte 0 (and byte 3) of a position reply we send (reference §3.1).
POSITION_MARKER: Final = 0x80

TORQUE_LIMIT: Final = 8191
TORQUE_SLOTS: Final = 4
TORQUE_PROP: Final = 42
_T_MASK: Final = 0x3FFF
_T_SIGN: Final = 0x2000

#: precomputed ids: puck n → group 3 / group 7
_POS_ID: Final = tuple(GROUP_FLAG | n << 5 | Group.MOTOR_POSITION for n in range(MAX_NODE + 1))
_SEC_ID: Final = tuple(GROUP_FLAG | n << 5 | Group.SECONDARY_POSITION for n in range(MAX_NODE + 1))


@dataclass(frozen=True, slots=True)
class PositionReply:
    """Packed position from puck ``sender``: motor counts and, for DLC 6, the secondary."""

    sender: int
    position: int
    secondary: int | None = None
    group: int = Group.MOTOR_POSITION


@dataclass(frozen=True, slots=True)
class TorqueCommand:
    """Packed torques for one group: four slot values (puck torque units)."""

    group: int
    slots: tuple[int, int, int, int]
    prop_id: int = TORQUE_PROP

    def for_pidx(self, pidx: int) -> int:
        """The torque a puck with PIDX ``pidx`` (1..4) takes from this frame."""
        if not 1 <= pidx <= TORQUE_SLOTS:
            raise ProtocolError(f"PIDX {pidx} is not a torque slot (1..4)")
        return self.slots[pidx - 1]


# --- positions ---------------------------------------------------------------------------


def wrap22(counts: int) -> int:
    """The 22-bit two's-complement value that travels for a 32-bit count."""
    v = counts & _P_MASK
    return v - (1 << 22) if v & _P_SIGN else v


def pack_position(counts: int, marker: int = POSITION_MARKER) -> bytes:
    """Three bytes for ``counts`` (wrapped to 22 bits), top bits of byte 0 = ``marker``."""
    v = counts & _P_MASK
    return bytes((marker | v >> 16, (v >> 8) & 0xFF, v & 0xFF))


def make_position_reply(
    sender: int,
    counts: int,
    secondary: int | None = None,
    *,
    group: int = Group.MOTOR_POSITION,
    marker: int = POSITION_MARKER,
) -> CanFrame:
    """Device side: puck ``sender``'s reply to GET P (group 3) or GET JP (group 7)."""
    if not 1 <= sender <= MAX_NODE:
        raise ProtocolError(f"position reply sender {sender!r} is not a puck id (1..31)")
    can_id = _POS_ID[sender] if group == Group.MOTOR_POSITION else _SEC_ID[sender]
    data = pack_position(counts, marker)
    if secondary is not None:
        data += pack_position(secondary, marker)
    return checked_frame(can_id, data)  # a table id, 3 or 6 bytes


def _unpack22(d: bytes, i: int) -> int:
    v = (d[i] & 0x3F) << 16 | d[i + 1] << 8 | d[i + 2]
    return v - (1 << 22) if v & _P_SIGN else v


def parse_position(frame: CanFrame) -> PositionReply:
    """Host side: decode a packed position reply (group 3 or 7, DLC 3 or 6).

    Bits 7..6 of bytes 0 and 3 are ignored, as libbarrett does. Raises :class:`ProtocolError`.
    """
    can_id, d = frame.can_id, frame.data
    group = can_id & 0x1F
    if not can_id & GROUP_FLAG or group not in (3, 7) or not can_id & FROM_MASK:
        raise ProtocolError(f"0x{can_id:03X} is not a puck → group 3/7 position reply id")
    n = len(d)
    if n == 3:
        return PositionReply((can_id & FROM_MASK) >> 5, _unpack22(d, 0), None, group)
    if n == 6:
        return PositionReply((can_id & FROM_MASK) >> 5, _unpack22(d, 0), _unpack22(d, 3), group)
    raise ProtocolError(f"position reply 0x{can_id:03X} has DLC {n}; expected 3 or 6")


#: id bits a group-3 position reply has set: GROUP_FLAG and destination 3 (FROM must be != 0)
_GROUP3: Final = GROUP_FLAG | Group.MOTOR_POSITION
_TO_GROUP: Final = GROUP_FLAG | 0x1F


def position_of(frame: CanFrame) -> tuple[int, int]:
    """``(sender, position)`` of :func:`parse_position`, without building the reply value:
    the per-frame entry for who reads only those two (the host's collection of a cycle, the
    safety puck's overhearing). A DLC-3 group-3 reply is decoded here from the id and bytes;
    any other frame goes through :func:`parse_position` (same values, same errors)."""
    can_id, d = frame.can_id, frame.data
    if len(d) == 3 and can_id & _TO_GROUP == _GROUP3 and can_id & FROM_MASK:
        v = (d[0] & 0x3F) << 16 | d[1] << 8 | d[2]
        return (can_id & FROM_MASK) >> 5, v - (1 << 22) if v & _P_SIGN else v
    reply = parse_position(frame)
    return reply.sender, reply.position


# --- torques -----------------------------------------------------------------------------


def torque_slot(value: float) -> int:
    """libbarrett's value preparation: clamp to ±8191, then floor (so -0.5 → -1).

    NaN raises :class:`ProtocolError` (libbarrett would send an undefined value).
    """
    if math.isnan(value):
        raise ProtocolError("torque is NaN")
    if value >= TORQUE_LIMIT:
        return TORQUE_LIMIT
    if value <= -TORQUE_LIMIT:
        return -TORQUE_LIMIT
    return math.floor(value)


def pack_torques(slots: Sequence[int], prop_id: int = TORQUE_PROP) -> bytes:
    """Eight bytes for four slot integers (each -8192..8191)."""
    if len(slots) != TORQUE_SLOTS:
        raise ProtocolError(f"a packed torque frame has 4 slots, got {len(slots)}")
    word = 0
    for s in slots:
        if not -8192 <= s <= 8191:
            raise ProtocolError(f"torque slot value {s} does not fit 14 bits (-8192..8191)")
        word = word << 14 | (s & _T_MASK)
    return bytes((prop_id | 0x80,)) + word.to_bytes(7, "big")


def make_torques(group: int, torques: Sequence[float], *, prop_id: int = TORQUE_PROP) -> CanFrame:
    """Host side: the packed torque frame for ``group`` from 0..4 values in puck units.

    Each value is clamped to ±8191 and floored; missing slots are 0.
    """
    n = len(torques)
    if n > TORQUE_SLOTS:
        raise ProtocolError(f"at most 4 torques per packed frame, got {n}")
    if not 0 <= group <= MAX_NODE:
        raise ProtocolError(f"group {group!r} is not 0..31")
    if not 0 <= prop_id <= 0x7F:
        raise ProtocolError(f"property id {prop_id!r} is not 0..127")
    word = 0
    for i in range(TORQUE_SLOTS):
        s = torque_slot(torques[i]) if i < n else 0
        word = word << 14 | (s & _T_MASK)
    # group and prop_id checked above: an 11-bit id and 8 bytes
    return checked_frame(GROUP_FLAG | group, bytes((prop_id | 0x80,)) + word.to_bytes(7, "big"))


def unpack_torques(data: bytes) -> tuple[int, int, int, int]:
    """The four sign-extended 14-bit slots of a packed torque payload (DLC 8)."""
    if len(data) != 8:
        raise ProtocolError(f"packed torques have DLC 8, got {len(data)}")
    word = int.from_bytes(data[1:], "big")
    a, b, c, d = word >> 42, (word >> 28) & _T_MASK, (word >> 14) & _T_MASK, word & _T_MASK
    return (
        a - 0x4000 if a & _T_SIGN else a,
        b - 0x4000 if b & _T_SIGN else b,
        c - 0x4000 if c & _T_SIGN else c,
        d - 0x4000 if d & _T_SIGN else d,
    )


def parse_torques(frame: CanFrame) -> TorqueCommand:
    """Device side: decode a packed torque frame (host → group, DLC 8, SET flag)."""
    can_id, d = frame.can_id, frame.data
    if not can_id & GROUP_FLAG or can_id & FROM_MASK:
        raise ProtocolError(f"0x{can_id:03X} is not a host → group id (packed torques)")
    if len(d) != 8:
        raise ProtocolError(f"packed torques 0x{can_id:03X} have DLC {len(d)}; expected 8")
    if not d[0] & 0x80:
        raise ProtocolError(f"packed torques 0x{can_id:03X} byte 0 = 0x{d[0]:02X} lacks the SET flag")
    return TorqueCommand(can_id & 0x1F, unpack_torques(d), d[0] & 0x7F)


def make_wam_torques(
    puck_torques: Sequence[float], *, prop_id: int = TORQUE_PROP
) -> tuple[CanFrame, CanFrame]:
    """Both frames for a 7-DOF WAM: pucks 1-4 → group 1 slots 1-4, pucks 5-7 → group 2
    slots 1-3 (slot 4 = 0), libbarrett's fixed order (PIDX = id, id - 4)."""
    if len(puck_torques) != 7:
        raise ProtocolError(f"a 7-DOF WAM takes 7 puck torques, got {len(puck_torques)}")
    return (
        make_torques(Group.LOWER_WAM, puck_torques[:4], prop_id=prop_id),
        make_torques(Group.UPPER_WAM, puck_torques[4:], prop_id=prop_id),
    )

