"""Property-based round trips over full ranges, and malformed input → ProtocolError only."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wamcell.errors import ProtocolError
from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame

node = st.integers(0, 31)
puck_id = st.integers(1, 31)
prop = st.integers(0, 127)
int16 = st.integers(-(1 << 15), (1 << 15) - 1)
int32 = st.integers(-(1 << 31), (1 << 31) - 1)
slot = st.integers(-8191, 8191)


@given(node, st.booleans(), prop)
def test_get(dest: int, group: bool, p: int) -> None:
    assert puck.parse_host_frame(puck.make_get(dest, p, group=group)) == puck.GetRequest(dest, group, p)


@given(node, st.booleans(), prop, int16, st.sampled_from([4, 6]))
def test_set16(dest: int, group: bool, p: int, v: int, dlc: int) -> None:
    frame = puck.make_set(dest, p, v, group=group, dlc=dlc)
    assert puck.parse_host_frame(frame) == puck.SetRequest(dest, group, p, v, dlc)


@given(node, st.booleans(), prop, int32)
def test_set32(dest: int, group: bool, p: int, v: int) -> None:
    assert puck.parse_set(puck.make_set(dest, p, v, group=group)).value == v


@given(puck_id, prop, int16)
def test_reply16(sender: int, p: int, v: int) -> None:
    assert puck.parse_reply(puck.make_reply(sender, p, v), p) == puck.PropertyReply(sender, p, v, 4)


@given(puck_id, prop, int32)
def test_reply32(sender: int, p: int, v: int) -> None:
    assert puck.parse_reply(puck.make_reply(sender, p, v, width=32)).value == v


@given(st.integers(-(1 << 40), 1 << 40), st.integers(16, 32))
def test_wrap_keeps_low_bits(v: int, width: int) -> None:
    w = puck.wrap(v, width)
    assert -(1 << (width - 1)) <= w < 1 << (width - 1)
    assert (w - v) % (1 << width) == 0


@given(puck_id, st.integers(-(1 << 31), (1 << 31) - 1), st.none() | st.integers(-(1 << 31), (1 << 31) - 1))
def test_position(sender: int, counts: int, secondary: int | None) -> None:
    got = puck.parse_position(puck.make_position_reply(sender, counts, secondary))
    assert got.sender == sender
    assert got.position == puck.wrap22(counts)
    assert got.secondary == (None if secondary is None else puck.wrap22(secondary))
    assert puck.POSITION_MIN <= got.position <= puck.POSITION_MAX


@given(st.integers(puck.POSITION_MIN, puck.POSITION_MAX))
def test_position_in_range_is_exact(counts: int) -> None:
    assert puck.parse_position(puck.make_position_reply(1, counts)).position == counts


@given(st.integers(0, 31), st.lists(slot, min_size=0, max_size=4))
def test_torques_exact_integers(group: int, slots: list[int]) -> None:
    cmd = puck.parse_torques(puck.make_torques(group, slots))
    assert cmd.group == group
    assert cmd.slots == tuple(slots + [0] * (4 - len(slots)))


@given(st.lists(st.floats(allow_nan=False), min_size=4, max_size=4))
def test_torques_clamp_then_floor(values: list[float]) -> None:
    cmd = puck.parse_torques(puck.make_torques(1, values))
    for v, s in zip(values, cmd.slots, strict=True):
        assert s == (8191 if v >= 8191 else -8191 if v <= -8191 else math.floor(v))


@given(st.lists(st.integers(-8192, 8191), min_size=4, max_size=4))
def test_pack_unpack_full_14bit_range(slots: list[int]) -> None:
    assert puck.unpack_torques(puck.pack_torques(slots)) == tuple(slots)


def test_nan_torque_is_refused() -> None:
    with pytest.raises(ProtocolError, match="NaN"):
        puck.make_torques(1, [0.0, math.nan])


@given(st.sampled_from(list(puck.FtChannel)), st.tuples(int16, int16, int16), st.none() | st.integers(0, 255))
def test_ft(ch: puck.FtChannel, raw: tuple[int, int, int], flags: int | None) -> None:
    ft = puck.parse_ft(puck.make_ft_frame(ch, raw, flags=flags))
    assert (ft.channel, ft.raw, ft.flags) == (ch, raw, flags)


@given(puck_id, st.integers(0, 4), st.tuples(*[st.integers(0, 4095)] * 5))
def test_tactile(sender: int, seq: int, cells: tuple[int, int, int, int, int]) -> None:
    t = puck.parse_tactile_full(puck.make_tactile_full(sender, seq, cells))
    assert (t.sender, t.seq, t.cells) == (sender, seq, cells)


levels = st.sampled_from(list(puck.Level))


pendant = st.builds(
    puck.PendantState, levels, levels, levels, levels, levels, st.integers(0, 255), st.booleans(),
    st.booleans(), st.sampled_from(list(puck.Button)),
)


@given(pendant)
def test_pen(state: puck.PendantState) -> None:
    value = puck.encode_pen(state)
    assert 0 <= value < 1 << 28
    assert puck.decode_pen(value) == state
    # a PEN travels as a 32-bit reply
    assert puck.decode_pen(puck.parse_reply(puck.make_reply(10, 43, value, width=32)).value) == state


frames = st.builds(CanFrame, st.integers(0, 0x7FF), st.binary(max_size=8))


@given(frames)
def test_random_frames_raise_only_protocol_error(frame: CanFrame) -> None:
    parsers = (
        puck.decode, puck.describe, puck.parse_host_frame, puck.parse_get, puck.parse_set,
        puck.parse_reply, puck.parse_position, puck.parse_torques, puck.parse_ft, puck.parse_tactile_full,
    )
    for parse in parsers:
        try:
            parse(frame)
        except ProtocolError as e:
            assert str(e)  # says what was wrong


def _is_constructed(frame: CanFrame) -> bool:
    """``frame`` is what the checked constructor makes of its fields (builders fill frames
    through ``checked_frame``, without running the checks again)."""
    want = CanFrame(frame.can_id, frame.data)
    return (type(frame) is CanFrame and type(frame.data) is bytes and repr(frame) == repr(want)
            and frame == want and hash(frame) == hash(want) and frame.timestamp == 0.0)


@given(st.data())
def test_builders_frames_are_the_constructors(data: st.DataObject) -> None:
    dest, group, p, v = data.draw(node), data.draw(st.booleans()), data.draw(prop), data.draw(int16)
    sender, width = data.draw(puck_id), data.draw(st.sampled_from([16, 32]))
    counts = data.draw(st.integers(-(1 << 24), 1 << 24))
    secondary = data.draw(st.one_of(st.none(), st.integers(-(1 << 24), 1 << 24)))
    torques = data.draw(st.lists(st.floats(-1e5, 1e5), max_size=4))
    frames = [puck.make_get(dest, p, group=group), puck.make_set(dest, p, v, group=group, dlc=4),
              puck.make_set(dest, p, v, group=group), puck.make_reply(sender, p, v, width=width),
              puck.make_position_reply(sender, counts, secondary),
              puck.make_position_reply(sender, counts, group=puck.Group.SECONDARY_POSITION),
              puck.make_torques(dest, torques, prop_id=p), *puck.make_wam_torques((torques + [0.5] * 7)[:7])]
    for frame in frames:
        assert _is_constructed(frame)
        again = frame.restamped(1.5)
        assert type(again) is CanFrame and again == frame and again.timestamp == 1.5
    with pytest.raises(AttributeError):
        frames[0].can_id = 1  # type: ignore[misc]  # still frozen


def _plain_or_error(frame: CanFrame) -> tuple[int, int] | str:
    try:
        reply = puck.parse_position(frame)
    except ProtocolError as e:
        return str(e)
    return reply.sender, reply.position


def _fast_or_error(frame: CanFrame) -> tuple[int, int] | str:
    try:
        return puck.position_of(frame)
    except ProtocolError as e:
        return str(e)


#: ids near the position replies' (group 3 and 7, host and puck senders, directed) and any id
position_ids = st.one_of(st.integers(0, 0x7FF), st.builds(lambda n, g, f: f | n << 5 | g,
                         st.integers(0, 31), st.sampled_from([3, 7, 2, 6]), st.sampled_from([0, 0x400])))


@given(position_ids, st.binary(max_size=8))
def test_position_of_is_parse_positions(can_id: int, data: bytes) -> None:
    """The per-frame entry gives parse_position's (sender, position), or its very error."""
    frame = CanFrame(can_id, data)
    assert _fast_or_error(frame) == _plain_or_error(frame)


def test_position_of_decodes_every_22_bit_pattern_edge() -> None:
    fast = 0
    for n in range(32):
        for top in range(256):
            for lo in (b"\x00\x00", b"\x00\x01", b"\xff\xff", b"\x80\x00", b"\x7f\xff"):
                for data in (bytes((top,)) + lo, bytes((top,)) + lo + bytes((top,)) + lo):
                    frame = CanFrame(0x400 | n << 5 | 3, data)
                    assert _fast_or_error(frame) == _plain_or_error(frame)
                    fast += n > 0 and len(data) == 3
    assert fast == 31 * 256 * 5  # puck senders, DLC 3: the frames decoded from the id and bytes


@given(st.integers())
def test_random_pen_values(value: int) -> None:
    try:
        puck.decode_pen(value)
    except ProtocolError as e:
        assert "one-hot" in str(e)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("001#", "DLC 0"),
        ("001#8500", "DLC 2"),
        ("001#0500", "DLC 2"),        # GET-shaped but two bytes
        ("001#05000200", "SET flag"),  # DLC 4 without 0x80
        ("001#85010200", "byte 1"),
        ("001#AA00000000000000", "DLC 8"),  # packed torques must go to a group
        ("401#2A00000000000000", "SET flag"),
        ("426#850002", "DLC 3"),
        ("423#80", "DLC 1"),
        ("423#8000000000", "DLC 5"),
        ("021#05", "directed"),
        ("50A#0001", "DLC 2"),
        ("569#F100020030040000", "sequence 15"),
    ],
)
def test_malformed_frames_say_why(text: str, why: str) -> None:
    with pytest.raises(ProtocolError, match=why):
        puck.decode(CanFrame.parse(text))


def test_reply_for_wrong_property() -> None:
    with pytest.raises(ProtocolError, match="expected 5"):
        puck.parse_reply(puck.make_reply(1, 8, 2), 5)


@pytest.mark.parametrize(
    ("call", "why"),
    [
        (lambda: puck.make_set(1, 5, 1 << 31), "does not fit"),
        (lambda: puck.make_set(1, 5, 40000, dlc=4), "does not fit"),
        (lambda: puck.make_set(1, 5, 1, dlc=5), "DLC 4 or 6"),
        (lambda: puck.make_get(32, 5), "5-bit"),
        (lambda: puck.make_get(1, 128), "0..127"),
        (lambda: puck.make_reply(0, 5, 1), "host"),
        (lambda: puck.make_torques(1, [0, 0, 0, 0, 0]), "at most 4"),
        (lambda: puck.pack_torques([8192, 0, 0, 0]), "14 bits"),
        (lambda: puck.make_position_reply(0, 1), "puck id"),
        (lambda: puck.make_wam_torques([0.0] * 6), "7 puck torques"),
        (lambda: puck.ft_raw(puck.FtChannel.FORCE, (200.0, 0.0, 0.0)), "out of range"),
        (lambda: puck.TorqueCommand(1, (0, 0, 0, 0)).for_pidx(5), "PIDX"),
        (lambda: puck.parse_target("x3"), "neither"),
    ],
)
def test_bad_arguments_raise_protocol_error(call: object, why: str) -> None:
    with pytest.raises(ProtocolError, match=why):
        call()  # type: ignore[operator]
