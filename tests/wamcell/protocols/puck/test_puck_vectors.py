"""Reference §6 vectors, both directions: the host builds/parses, the device parses/builds."""

from __future__ import annotations

import pytest
from puck_vectors import (
    COUNTS_TO_JOINTS,
    FT_FRAMES,
    MANUAL_POSITIONS,
    POSITIONS,
    PROPERTIES,
    TACTILE,
    TORQUES,
    WAM_TORQUE_SLOTS,
    WAM_TORQUES,
    Vec,
)

from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame
from wamcell.transmission import transmission

WAM7W = transmission("wam7w")


@pytest.mark.parametrize(("vec", "group", "inputs", "slots"), TORQUES, ids=lambda v: getattr(v, "name", ""))
def test_packed_torques(vec: Vec, group: int, inputs: tuple[float, ...], slots: tuple[int, ...]) -> None:
    prop = vec.data[0] & 0x7F
    assert puck.make_torques(group, inputs, prop_id=prop) == vec.frame  # host builds
    cmd = puck.parse_torques(vec.frame)  # device parses
    assert cmd.group == group and cmd.prop_id == prop and cmd.slots == slots
    assert [cmd.for_pidx(i) for i in (1, 2, 3, 4)] == list(slots)
    assert isinstance(puck.parse_host_frame(vec.frame), puck.TorqueCommand)


@pytest.mark.parametrize(
    ("case", "slots"), zip(WAM_TORQUES, WAM_TORQUE_SLOTS, strict=True), ids=lambda c: c[0][:6]
)
def test_wam7w_joint_torques(
    case: tuple[str, tuple[float, ...], Vec, Vec], slots: tuple[tuple[int, ...], tuple[int, ...]]
) -> None:
    _, jt, g1, g2 = case
    frames = puck.make_wam_torques(list(WAM7W.puck_torques(jt)))
    assert frames == (g1.frame, g2.frame)
    assert (puck.parse_torques(frames[0]).slots, puck.parse_torques(frames[1]).slots) == slots


@pytest.mark.parametrize(
    ("vec", "node", "counts", "decoded", "secondary"), POSITIONS, ids=lambda v: getattr(v, "name", "")
)
def test_packed_positions(vec: Vec, node: int, counts: int, decoded: int, secondary: int | None) -> None:
    assert puck.make_position_reply(node, counts, secondary) == vec.frame  # device builds
    assert puck.parse_position(vec.frame) == puck.PositionReply(node, decoded, secondary)  # host parses
    assert puck.position_of(vec.frame) == (node, decoded)  # the per-frame entry reads the same
    assert str(puck.make_get(puck.Group.WAM, 48, group=True)) == "404#30"  # the request for all


@pytest.mark.parametrize(("frame", "value"), MANUAL_POSITIONS)
def test_manual_marker_bits_are_ignored(frame: CanFrame, value: int) -> None:
    assert puck.parse_position(frame).position == value
    assert puck.position_of(frame)[1] == value


@pytest.mark.parametrize(("counts", "joints"), COUNTS_TO_JOINTS)
def test_counts_to_joints(counts: tuple[int, ...], joints: tuple[float, ...]) -> None:
    assert WAM7W.counts_to_joints(counts) == pytest.approx(joints, abs=1e-6)


@pytest.mark.parametrize(("vec", "kind", "fields"), PROPERTIES, ids=lambda v: getattr(v, "name", ""))
def test_properties(vec: Vec, kind: str, fields: tuple[int, ...]) -> None:
    if kind == "get":
        dest, group, prop = fields
        assert puck.make_get(dest, prop, group=bool(group)) == vec.frame
        assert puck.parse_host_frame(vec.frame) == puck.GetRequest(dest, bool(group), prop)
    elif kind == "set":
        dest, group, prop, value, dlc = fields
        assert puck.make_set(dest, prop, value, group=bool(group), dlc=dlc) == vec.frame
        assert puck.parse_host_frame(vec.frame) == puck.SetRequest(dest, bool(group), prop, value, dlc)
    else:
        sender, prop, value, width = fields
        assert puck.make_reply(sender, prop, value, width=width) == vec.frame
        assert puck.parse_reply(vec.frame, prop) == puck.PropertyReply(sender, prop, value, vec.frame.dlc)


def test_pen_vector_decodes() -> None:
    pen = puck.decode_pen(0x0D3F1249)
    assert pen == puck.PendantState(idle_light=True, button=puck.Button.NONE)
    assert pen.char == "0"
    assert puck.encode_pen(pen) == 0x0D3F1249


def test_dlc4_set_as_in_the_wiki() -> None:
    # wiki: 0x00A AF 00 7B 12 = SET TL1 = 4731 with a 16-bit value
    frame = CanFrame(0x00A, bytes.fromhex("AF007B12"))
    assert puck.parse_host_frame(frame) == puck.SetRequest(10, False, 47, 4731, 4)
    assert puck.make_set(10, 47, 4731, dlc=4) == frame


@pytest.mark.parametrize(("vec", "channel", "raw", "values"), FT_FRAMES, ids=lambda v: getattr(v, "name", ""))
def test_ft_frames(vec: Vec, channel: str, raw: tuple[int, int, int], values: tuple[float, ...]) -> None:
    ch = puck.FtChannel[channel.upper()]
    assert puck.ft_raw(ch, values) == raw
    assert puck.make_ft_frame(ch, raw) == vec.frame
    ft = puck.parse_ft(vec.frame)
    assert ft.channel is ch and ft.raw == raw and ft.flags is None
    assert ft.values == pytest.approx(values, abs=1e-6)


def test_ft_flags_byte() -> None:
    frame = puck.make_ft_frame(puck.FtChannel.FORCE, (0, 0, 0), flags=0x80)
    assert frame == CanFrame(0x50A, bytes.fromhex("00000000000080"))
    assert puck.parse_ft(frame).flags == 0x80


def test_tactile_full() -> None:
    vec, cells = TACTILE
    assert puck.make_tactile_full(11, 0, cells) == vec.frame
    t = puck.parse_tactile_full(vec.frame)
    assert (t.sender, t.seq, t.cells) == (11, 0, cells)
    assert t.pressures == pytest.approx((1.0, 0.125, 0.1875, 0.25, 0.996), abs=1e-3)


def test_defineposition_home_counts() -> None:
    # reference §5.4: definePosition(home) on wam7w
    assert WAM7W.joints_to_counts((0, -2, 0, 3.13, 0, 0, 0)) == (0, -36833, 36832, -36728, 0, 0, 0)
