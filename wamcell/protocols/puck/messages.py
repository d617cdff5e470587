"""Property GET / SET / reply frames, both directions (reference §2.1-§2.3).

Layouts (byte 0 first)::

    GET    DLC 1   [id]                                   id < 0x80
    SET    DLC 4   [id|0x80, 0x00, v0, v1]                16-bit value, little-endian
           DLC 6   [id|0x80, 0x00, v0, v1, v2, v3]        32-bit value, little-endian
    reply  same as SET, sent by puck n to group 6 (id 0x406 | n << 5)

Values are two's complement and sign-extended from the top bit of the last byte, so DLC 4
carries -32768..32767 and DLC 6 carries int32. libbarrett always sends SET with DLC 6; real
documentation also shows DLC 4 SETs, so the device side accepts both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from wamcell.errors import ProtocolError
from wamcell.protocols.frame import CanFrame, checked_frame
from wamcell.protocols.puck.ids import FROM_MASK, GROUP_FLAG, HOST, NODE_ID_BITS, Group, bus_id

SET_FLAG: Final = 0x80
PROP_MASK: Final = 0x7F
INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1

_RANGE: Final = {4: (INT16_MIN, INT16_MAX), 6: (INT32_MIN, INT32_MAX)}
_DLC_OF_WIDTH: Final = {16: 4, 32: 6}


@dataclass(frozen=True, slots=True)
class GetRequest:
    """GET ``prop_id`` sent by ``sender`` (the host) to node or group ``dest``."""

    dest: int
    group: bool
    prop_id: int
    sender: int = HOST


@dataclass(frozen=True, slots=True)
class SetRequest:
    """SET ``prop_id`` = ``value`` (DLC 4 = 16-bit, DLC 6 = 32-bit)."""

    dest: int
    group: bool
    prop_id: int
    value: int
    dlc: int = 6
    sender: int = HOST


@dataclass(frozen=True, slots=True)
class PropertyReply:
    """Reply from puck ``sender``: ``prop_id`` = ``value``, on group 6 with DLC 4 or 6."""

    sender: int
    prop_id: int
    value: int
    dlc: int


def wrap(value: int, width: int) -> int:
    """``value`` reduced to a signed ``width``-bit integer (what a firmware variable holds)."""
    mask = (1 << width) - 1
    v = value & mask
    return v - (1 << width) if v >> (width - 1) else v


def dlc_for_width(width: int) -> int:
    try:
        return _DLC_OF_WIDTH[width]
    except KeyError:
        raise ProtocolError(f"property width {width} is not 16 or 32 bits") from None


def _check_prop(prop_id: int) -> None:
    if not isinstance(prop_id, int) or not 0 <= prop_id <= PROP_MASK:
        raise ProtocolError(f"property id {prop_id!r} is not 0..127")


def _value_bytes(prop_id: int, value: int, dlc: int) -> bytes:
    _check_prop(prop_id)
    if dlc not in _RANGE:
        raise ProtocolError(f"a property value frame has DLC 4 or 6, not {dlc}")
    lo, hi = _RANGE[dlc]
    if not isinstance(value, int) or not lo <= value <= hi:
        raise ProtocolError(f"value {value!r} does not fit DLC {dlc} ({lo}..{hi})")
    return bytes((prop_id | SET_FLAG, 0)) + value.to_bytes(dlc - 2, "little", signed=True)


def _value_of(data: bytes, what: str) -> tuple[int, int]:
    """(prop_id, value) from a SET-shaped payload; raises :class:`ProtocolError`."""
    if len(data) not in _RANGE:
        raise ProtocolError(f"{what} has DLC {len(data)}; expected 4 (16-bit) or 6 (32-bit)")
    if not data[0] & SET_FLAG:
        raise ProtocolError(f"{what} byte 0 = 0x{data[0]:02X} lacks the 0x80 SET flag")
    if data[1] != 0:
        raise ProtocolError(f"{what} byte 1 = 0x{data[1]:02X}; must be 0x00")
    return data[0] & PROP_MASK, int.from_bytes(data[2:], "little", signed=True)


# --- host side: build requests, parse replies -------------------------------------------


def make_get(dest: int, prop_id: int, *, group: bool = False, sender: int = HOST) -> CanFrame:
    """GET ``prop_id`` from node ``dest`` (or group ``dest`` if ``group``): DLC 1."""
    _check_prop(prop_id)
    return checked_frame(bus_id(sender, dest, group=group), bytes((prop_id,)))  # both checked


def make_set(
    dest: int, prop_id: int, value: int, *, group: bool = False, dlc: int = 6, sender: int = HOST
) -> CanFrame:
    """SET ``prop_id`` = ``value`` on node/group ``dest``; DLC 6 (libbarrett) or 4."""
    return checked_frame(bus_id(sender, dest, group=group), _value_bytes(prop_id, value, dlc))  # checked


def parse_reply(frame: CanFrame, expect_prop: int | None = None) -> PropertyReply:
    """Decode a group-6 property reply, checking it as libbarrett's ``StandardParser`` does.

    ``expect_prop``, if given, must match ``byte0 & 0x7F``. Raises :class:`ProtocolError`.
    """
    can_id = frame.can_id
    if can_id & (GROUP_FLAG | 0x1F) != GROUP_FLAG | Group.OTHER or not can_id & FROM_MASK:
        raise ProtocolError(f"0x{can_id:03X} is not a puck → group 6 property reply id")
    prop_id, value = _value_of(frame.data, f"reply 0x{can_id:03X}")
    if expect_prop is not None and prop_id != expect_prop:
        raise ProtocolError(f"reply 0x{can_id:03X} is for property {prop_id}, expected {expect_prop}")
    return PropertyReply((can_id & FROM_MASK) >> NODE_ID_BITS, prop_id, value, len(frame.data))


# --- device side: parse requests, build replies -----------------------------------------


def parse_get(frame: CanFrame) -> GetRequest:
    """Decode a GET (DLC 1, bit 7 clear). Raises :class:`ProtocolError`."""
    data = frame.data
    if len(data) != 1:
        raise ProtocolError(f"GET 0x{frame.can_id:03X} has DLC {len(data)}; a GET has DLC 1")
    if data[0] & SET_FLAG:
        raise ProtocolError(f"GET 0x{frame.can_id:03X} byte 0 = 0x{data[0]:02X} has the SET flag")
    can_id = frame.can_id
    return GetRequest(can_id & 0x1F, bool(can_id & GROUP_FLAG), data[0], (can_id & FROM_MASK) >> 5)


def parse_set(frame: CanFrame) -> SetRequest:
    """Decode a SET (DLC 4 or 6). Raises :class:`ProtocolError`."""
    can_id = frame.can_id
    prop_id, value = _value_of(frame.data, f"SET 0x{can_id:03X}")
    return SetRequest(
        can_id & 0x1F, bool(can_id & GROUP_FLAG), prop_id, value, len(frame.data), (can_id & FROM_MASK) >> 5
    )


def make_reply(sender: int, prop_id: int, value: int, *, width: int = 16) -> CanFrame:
    """Reply from puck ``sender`` to group 6 with a ``width``-bit value (DLC 4 or 6).

    ``value`` must already fit the width (devices keep values wrapped, see :func:`wrap`).
    """
    if sender == HOST:
        raise ProtocolError("the host (node 0) does not send property replies")
    data = _value_bytes(prop_id, value, dlc_for_width(width))
    return checked_frame(bus_id(sender, Group.OTHER, group=True), data)  # both checked
