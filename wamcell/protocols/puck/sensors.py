"""Sensor frames: the F/T sensor (node 8) and tactile FULL data (reference §3.3).

F/T: a GET FT (54) to node 8 is answered by two frames, force on group 10 (``0x50A``) and
torque on group 11 (``0x50B``); GET A (64) by one accelerometer frame on group 12 (``0x50C``).
Each carries three little-endian int16 (x: bytes 0-1, y: 2-3, z: 4-5) and, with DLC 7, a
flags byte (bit 7 re-tare needed / in progress, bit 6 bad). Scales: force N = raw/256,
torque N·m = raw/4096, acceleration (g, probably) = raw/1024.

Tactile FULL: five DLC-8 frames to group 9; byte 0 bits 7..4 = sequence 0..4, then five
12-bit unsigned cells big-endian (A = byte0[3:0]‖byte1, B = byte2‖byte3[7:4], C =
byte3[3:0]‖byte4, D = byte5‖byte6[7:4], E = byte6[3:0]‖byte7), N/cm² = raw/256.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

from wamcell.errors import ProtocolError
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck.ids import FROM_MASK, GROUP_FLAG, Group, Node, bus_id


class FtChannel(IntEnum):
    """F/T frame kinds, valued by their feedback group."""

    FORCE = Group.FT_FORCE
    TORQUE = Group.FT_TORQUE
    ACCEL = Group.FT_ACCEL


#: raw units per SI unit (N, N·m, g)
FT_SCALE: Final = {FtChannel.FORCE: 256.0, FtChannel.TORQUE: 4096.0, FtChannel.ACCEL: 1024.0}
FT_FLAG_RETARE: Final = 0x80
FT_FLAG_BAD: Final = 0x40
TACTILE_SCALE: Final = 256.0
TACTILE_CELLS: Final = 24


@dataclass(frozen=True, slots=True)
class FtFrame:
    """One F/T frame: raw int16 x, y, z; ``flags`` is the DLC-7 status byte or ``None``."""

    channel: FtChannel
    raw: tuple[int, int, int]
    flags: int | None = None
    sender: int = Node.FORCE_TORQUE

    @property
    def values(self) -> tuple[float, float, float]:
        """x, y, z in N (force), N·m (torque) or g (accel)."""
        s = FT_SCALE[self.channel]
        return (self.raw[0] / s, self.raw[1] / s, self.raw[2] / s)


@dataclass(frozen=True, slots=True)
class TactileFrame:
    """One tactile FULL frame: sequence 0..4 and five raw 12-bit cells (5·seq .. 5·seq+4)."""

    sender: int
    seq: int
    cells: tuple[int, int, int, int, int]

    @property
    def pressures(self) -> tuple[float, ...]:
        """Cell pressures, N/cm²; cell E of sequence 4 (cell 24) does not exist and is dropped."""
        vals = tuple(c / TACTILE_SCALE for c in self.cells)
        return vals[:4] if self.seq == 4 else vals


def ft_raw(channel: FtChannel, values: Sequence[float]) -> tuple[int, int, int]:
    """SI values → raw int16 (rounded to nearest); raises if a value does not fit int16."""
    if len(values) != 3:
        raise ProtocolError(f"F/T {channel.name.lower()} needs 3 values, got {len(values)}")
    s = FT_SCALE[channel]
    out = []
    for v in values:
        if math.isnan(v):
            raise ProtocolError(f"F/T {channel.name.lower()} value is NaN")
        r = round(v * s)
        if not -32768 <= r <= 32767:
            raise ProtocolError(f"F/T {channel.name.lower()} {v} is out of range ±{32767 / s:g}")
        out.append(r)
    return (out[0], out[1], out[2])


def make_ft_frame(
    channel: FtChannel, raw: Sequence[int], *, flags: int | None = None, sender: int = Node.FORCE_TORQUE
) -> CanFrame:
    """Device side: an F/T frame from ``sender`` (node 8) to the channel's group."""
    if len(raw) != 3 or not all(-32768 <= v <= 32767 for v in raw):
        raise ProtocolError(f"F/T frame needs three int16 values, got {tuple(raw)!r}")
    data = b"".join(v.to_bytes(2, "little", signed=True) for v in raw)
    if flags is not None:
        if not 0 <= flags <= 0xFF:
            raise ProtocolError(f"F/T flags {flags!r} are not one byte")
        data += bytes((flags,))
    return CanFrame(bus_id(sender, int(channel), group=True), data)


def parse_ft(frame: CanFrame) -> FtFrame:
    """Host side: decode an F/T frame (groups 10-12, DLC 6 or 7)."""
    can_id, d = frame.can_id, frame.data
    group = can_id & 0x1F
    if not can_id & GROUP_FLAG or group not in (10, 11, 12):
        raise ProtocolError(f"0x{can_id:03X} is not an F/T group 10/11/12 id")
    if len(d) not in (6, 7):
        raise ProtocolError(f"F/T frame 0x{can_id:03X} has DLC {len(d)}; expected 6 or 7")
    raw = (
        int.from_bytes(d[0:2], "little", signed=True),
        int.from_bytes(d[2:4], "little", signed=True),
        int.from_bytes(d[4:6], "little", signed=True),
    )
    return FtFrame(FtChannel(group), raw, d[6] if len(d) == 7 else None, (can_id & FROM_MASK) >> 5)


def make_tactile_full(sender: int, seq: int, cells: Sequence[int]) -> CanFrame:
    """Device side: one tactile FULL frame (group 9)."""
    if not 0 <= seq <= 4:
        raise ProtocolError(f"tactile sequence {seq} is not 0..4")
    if len(cells) != 5 or not all(0 <= c <= 0xFFF for c in cells):
        raise ProtocolError(f"tactile frame needs five 12-bit cells, got {tuple(cells)!r}")
    a, b, c, d, e = cells
    data = bytes((
        seq << 4 | a >> 8, a & 0xFF,
        b >> 4, (b & 0xF) << 4 | c >> 8, c & 0xFF,
        d >> 4, (d & 0xF) << 4 | e >> 8, e & 0xFF,
    ))
    return CanFrame(bus_id(sender, Group.TACT_FULL, group=True), data)


def parse_tactile_full(frame: CanFrame) -> TactileFrame:
    """Host side: decode a tactile FULL frame (group 9, DLC 8)."""
    can_id, d = frame.can_id, frame.data
    if not can_id & GROUP_FLAG or can_id & 0x1F != Group.TACT_FULL:
        raise ProtocolError(f"0x{can_id:03X} is not a group-9 tactile id")
    if len(d) != 8:
        raise ProtocolError(f"tactile frame 0x{can_id:03X} has DLC {len(d)}; expected 8")
    seq = d[0] >> 4
    if seq > 4:
        raise ProtocolError(f"tactile frame 0x{can_id:03X} has sequence {seq}; expected 0..4")
    cells = (
        (d[0] & 0xF) << 8 | d[1],
        d[2] << 4 | d[3] >> 4,
        (d[3] & 0xF) << 8 | d[4],
        d[5] << 4 | d[6] >> 4,
        (d[6] & 0xF) << 8 | d[7],
    )
    return TactileFrame((can_id & FROM_MASK) >> 5, seq, cells)
