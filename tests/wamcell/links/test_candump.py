"""candump log format: golden lines both ways, round trips, malformed lines, the file writer."""

from __future__ import annotations

import pathlib
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wamcell.errors import LinkClosed, ProtocolError
from wamcell.links.candump import (
    CandumpWriter,
    format_candump,
    format_candump_lines,
    iter_candump,
    parse_candump,
)
from wamcell.links.memory import MemoryBus
from wamcell.protocols.frame import CanFrame


def test_golden_format() -> None:
    frame = CanFrame(0x123, bytes.fromhex("DEADBEEF"), 1700000000.123456)
    assert format_candump(frame) == "(1700000000.123456) can0 123#DEADBEEF"
    assert format_candump(CanFrame(0x404, b"", 0.5), "vcan0") == "(0.500000) vcan0 404#"


_FRAMES = st.lists(st.builds(CanFrame, st.integers(0, 0x7FF), st.binary(max_size=8),
                             st.floats(0, 2e9, allow_nan=False)), max_size=20)


@given(_FRAMES, st.sampled_from(["can0", "left", "vcan12"]))
def test_bulk_lines_are_the_lines_one_by_one(frames: list[CanFrame], channel: str) -> None:
    assert format_candump_lines(frames, channel) == "".join(format_candump(f, channel) + "\n" for f in frames)


@pytest.mark.parametrize(("line", "frame", "stamp", "channel"), [
    ("(1700000000.123456) can0 123#DEADBEEF", CanFrame(0x123, bytes.fromhex("DEADBEEF")), 1700000000.123456,
     "can0"),
    ("(0.000001) vcan0 404#\n", CanFrame(0x404), 0.000001, "vcan0"),
    ("  can0  423   [3]  80 00 00", CanFrame(0x423, b"\x80\x00\x00"), 0.0, "can0"),
    ("(12.5)  can1  001   [0]", CanFrame(0x001), 12.5, "can1"),
    ("(1.0) can0 401#AA.00.04.00", CanFrame(0x401, bytes.fromhex("AA000400")), 1.0, "can0"),
])
def test_golden_parse(line: str, frame: CanFrame, stamp: float, channel: str) -> None:
    got, ch = parse_candump(line)
    assert (got, got.timestamp, ch) == (frame, stamp, channel)


@given(st.integers(0, 0x7FF), st.binary(max_size=8), st.integers(0, 2_000_000_000_000_000))
def test_round_trip(can_id: int, data: bytes, micros: int) -> None:
    frame = CanFrame(can_id, data, micros / 1e6)
    got, ch = parse_candump(format_candump(frame, "can3"))
    assert got == frame and ch == "can3"
    assert round(got.timestamp * 1e6) == pytest.approx(micros, abs=1)


@pytest.mark.parametrize(("line", "why"), [
    ("", "empty"),
    ("(1.0 can0 123#00", "is not '(SECONDS.MICROS)'"),
    ("(abc) can0 123#00", "is not a number"),
    ("(1.0) can0", "expected"),
    ("(1.0) can0 123#0", "odd number"),
    ("(1.0) can0 123#GG", "not hexadecimal"),
    ("(1.0) can0 12345678#00", "extended ids"),
    ("(1.0) can0 800#00", "11-bit"),
    ("(1.0) can0 123##100", "CAN-FD"),
    ("(1.0) can0 123#R", "remote"),
    ("(1.0) can0 123#00 extra", "unexpected text"),
    ("(1.0) can0 123#001122334455667788", "classic CAN allows 8"),
    ("can0 123 [2] 00", "DLC says 2 bytes but 1 follow"),
    ("can0 123 [x] 00", "is not a number"),
    ("can0 123 2 00 11", "expected"),
    ("can0 123 [1] 0011", "two hex digits"),
    ("can0 123 [1] remote", "remote"),
])
def test_malformed_lines(line: str, why: str) -> None:
    with pytest.raises(ProtocolError, match=re.escape(why)):
        parse_candump(line)


def test_iter_skips_comments_and_names_line() -> None:
    lines = ["# a comment", "", "(1.0) can0 404#30", "(2.0) can0 nonsense"]
    it = iter_candump(lines)
    assert next(it)[0] == CanFrame(0x404, b"\x30")
    with pytest.raises(ProtocolError, match=r"^line 4: "):
        next(it)


async def test_writer_logs_a_bus(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "bus.log"
    bus = MemoryBus()
    a, b = bus.attach("host"), bus.attach("puck")
    async with CandumpWriter(path, "can0") as writer:
        bus.add_tap(writer.tap)
        await a.send(CanFrame(0x404, b"\x30"))
        await b.send(CanFrame(0x423, b"\x80\x00\x00"))
        await writer.write(CanFrame(0x001, b"", 3.25))
        assert writer.count == 3
    with pytest.raises(LinkClosed):
        await writer.write(CanFrame(1))
    await bus.aclose()
    parsed = list(iter_candump(path.read_text().splitlines()))
    assert [str(fr) for fr, _ in parsed] == ["404#30", "423#800000", "001#"]
    assert parsed[2][0].timestamp == 3.25
    # append mode keeps what is there
    w2 = CandumpWriter(path, append=True)
    w2.write_nowait(CanFrame(0x002))
    await w2.flush()
    await w2.aclose()
    assert len(path.read_text().splitlines()) == 4


@pytest.mark.parametrize("batch", [1, 3, 512])
async def test_writer_batches_write_the_bytes_of_one_line_per_frame(tmp_path: pathlib.Path,
                                                                    batch: int) -> None:
    frames = [CanFrame(0x400 + i % 0x3FF, bytes([i % 256] * (i % 9)), 0.000125 * i) for i in range(1000)]
    path = tmp_path / "bus.log"
    writer = CandumpWriter(path, "left", batch=batch)
    for f in frames[:500]:
        writer.tap(f, "pucks")
    await writer.flush()  # what was kept is in the file after a flush
    assert path.read_text() == format_candump_lines(frames[:500], "left")
    for f in frames[500:]:
        writer.write_nowait(f)
    await writer.aclose()
    assert writer.count == 1000
    assert path.read_bytes() == "".join(format_candump(f, "left") + "\n" for f in frames).encode()
    with pytest.raises(LinkClosed):
        writer.write_nowait(frames[0])


def test_writer_dropped_unclosed_keeps_its_lines(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "bus.log"
    writer = CandumpWriter(path, batch=100)
    writer.write_nowait(CanFrame(0x123, b"\x01", 1.5))
    del writer  # as the file buffer would be written when its object goes
    assert path.read_text() == "(1.500000) can0 123#01\n"


def test_writer_batch_must_be_positive(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ValueError, match="batch"):
        CandumpWriter(tmp_path / "x.log", batch=0)


async def test_a_waiting_batch_gives_the_garbage_collector_nothing_to_count(tmp_path: pathlib.Path) -> None:
    """Frames made and dropped as a bus does (one per delivery): a batch that waits to be
    written must not keep them alive -- kept frame objects each count towards the next young
    collection and, promoted, towards full ones (a sim run went from 13 to ~150 young
    collections and one full one of 25-55 ms)."""
    import gc

    writer = CandumpWriter(tmp_path / "gc.log", "left", batch=512)
    gc.collect()
    gc.disable()
    try:
        before = gc.get_count()[0]
        for i in range(500):  # under one batch: nothing is formatted yet
            writer.tap(CanFrame(0x123, bytes((i & 0xFF, 2, 3)), timestamp=i * 1e-3))
        grown = gc.get_count()[0] - before
    finally:
        gc.enable()
    assert grown < 50, f"{grown} tracked objects outlived their frame's delivery"
    await writer.aclose()
    assert len((tmp_path / "gc.log").read_text().splitlines()) == 500
