"""The parts built for the deadline (issue 12): timerfd release points, the cell's pacer, the
telemetry writer thread, the loop's percentiles, CPU placement. Behaviour, never timing."""

from __future__ import annotations

import asyncio
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from daemons.arm.daemon import GcWatch
from daemons.loop import Samples
from emulators.cell import CellOptions, SimCell
from emulators.cell_server import Pacer
from experiments.realtime import Options, placement
from wamcell.clock import RealClock, SimClock, run_sim
from wamcell.errors import ConfigError
from wamcell.telemetry import CELL_TRUTH, TelemetryWriter, read
from wamcell.telemetry_thread import ThreadedWriter

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="timerfd is Linux's")


@linux
def test_precise_clock_serves_concurrent_sleepers_and_never_returns_early() -> None:
    clock = RealClock(spin_s=0.0, precise=True)
    assert clock.precise

    async def sleeper(dt: float, n: int) -> list[float]:
        early = []
        for _ in range(n):
            t = clock.now() + dt
            await clock.sleep_until(t)
            early.append(t - clock.now())
        return early

    async def main() -> list[list[float]]:
        # several tasks contend for the one timerfd: none may hang (a finished waiter must not
        # clear the next one's) and none may wake before its time
        return list(await asyncio.wait_for(asyncio.gather(
            sleeper(0.0005, 40), sleeper(0.0013, 20), sleeper(0.0021, 10)), 10.0))

    for early in asyncio.run(main()):
        assert max(early) <= 0.0


@pytest.mark.parametrize("duty", [1.0, 0.5])
def test_the_pacer_computes_what_the_simulated_cell_computes(duty: float) -> None:
    """Bounded slices (and the duty cap's rests) change when the plant computes, not what: run
    the pacer's substeps on simulated time and compare with the cell's own rest task (per
    substep, as --sim)."""
    scenario = Path(__file__).parents[3] / "scenarios" / "insertion.toml"

    async def run(paced: bool) -> np.ndarray:
        clock = SimClock()
        cell = SimCell(scenario, clock, CellOptions(rest_task=not paced), devices="emulated")
        await cell.start()
        if paced:
            pacer = Pacer(cell, clock, slice_s=1e-5, port_steps=0, duty=duty)
            pacer.attach()
            task = asyncio.ensure_future(pacer.run())
        await clock.sleep_until(clock.now() + 0.05)
        cell.plant.sync()
        q = cell.plant.q
        if paced:
            task.cancel()
        await cell.stop()
        return q

    ref, paced = run_sim(run(False)), run_sim(run(True))
    arms = np.r_[1:8, 9:16]  # both arms' joints (after each rail): held per substep, as --sim
    assert np.allclose(paced[arms], ref[arms], rtol=0, atol=1e-9)
    # the rails: a servo input set at a substep boundary acts from that substep (the pacer has
    # not yet stepped across it) instead of the next -- one substep of input timing, which real
    # time cannot resolve anyway (a sync rounds to the last boundary): micrometres
    assert np.allclose(paced, ref, atol=1e-5)


@pytest.mark.parametrize("duty", [1.0, 0.5])
def test_a_pacer_behind_rests_between_slices_only_under_a_duty_cap(duty: float) -> None:
    """A plant 50 ms behind wall time: with ``duty`` < 1 the pacer rests after a slice that
    left it behind (it never runs flat out -- RT throttling), at 1 it never does; either way
    it goes on catching up."""
    scenario = Path(__file__).parents[3] / "scenarios" / "insertion.toml"

    async def main() -> tuple[int, int]:
        clock = RealClock(spin_s=0.0, precise=True)
        cell = SimCell(scenario, clock, CellOptions(rest_task=False, pace_replies=False), devices="emulated")
        await cell.start()
        pacer = Pacer(cell, clock, slice_s=0.0004, port_steps=0, duty=duty)
        pacer.attach()
        pacer.base -= 0.05
        task = asyncio.ensure_future(pacer.run())
        await asyncio.sleep(0.1)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        await cell.stop()
        return pacer.rests, pacer.steps

    rests, steps = asyncio.run(main())
    assert steps > 0
    assert (rests > 0) == (duty < 1.0)


def test_threaded_writer_writes_every_record_as_it_was_when_written(tmp_path: Path) -> None:
    w = ThreadedWriter(TelemetryWriter(tmp_path / "t.mcap"))
    w.channel("/cell/truth", CELL_TRUTH)
    buf = np.zeros(6)
    for i in range(200):
        buf[:] = i  # the caller reuses its buffer at once: the snapshot must not tear
        w.write("/cell/truth", i * 0.002, {"t": i * 0.002, "object": buf, "contact": buf,
                                           "contact_force": float(i), "internal_force": 0.0,
                                           "env_displacement": buf[:3], "seat": buf[:4]})
    w.close()
    data = read(tmp_path / "t.mcap")["/cell/truth"]
    assert data["t"].size == 200 and w.count == 200
    assert np.array_equal(data["object"][:, 0], np.arange(200.0))


def test_threaded_writer_reraises_the_threads_error_on_close(tmp_path: Path) -> None:
    w = ThreadedWriter(TelemetryWriter(tmp_path / "t.mcap"))
    w.channel("/cell/truth", CELL_TRUTH)
    w.write("/cell/truth", 0.0, {"t": 0.0})  # fields missing: the encoder raises on the thread
    with pytest.raises(KeyError):
        w.close()


def test_samples_percentiles_and_gc_watch_counts() -> None:
    s = Samples(size=100)
    for x in range(1, 201):  # the window keeps the last 100
        s.add(x * 1e-6)
    p = s.percentiles_us("x")
    assert p["x_max_us"] == pytest.approx(200.0) and 140 < p["x_p50_us"] < 160
    g = GcWatch()
    g.start(freeze=False)
    import gc

    gc.collect(0)
    g.stop()
    assert g.as_dict()["gc_gen0"] >= 1 and g.pause_max_s >= 0


def test_cpu_placement() -> None:
    assert placement("auto", [0, 1]) == {"cell": "1", "left": "0", "right": "0"}
    assert placement("auto", [0]) == {}
    assert placement("", [0, 1]) == {} and placement("none", [0, 1]) == {}
    # the default of wamcell run --realtime: the cell on its own CPU (measured better on the
    # quiet 2-core host, Options.cpus)
    assert Options().cpus == "auto"
    assert placement("cell=1 left=0 right=0,1") == {"cell": "1", "left": "0", "right": "0,1"}
    with pytest.raises(ConfigError):
        placement("cell=x")
    with pytest.raises(ConfigError):
        placement("arm=0")


def test_timerfd_is_used_only_where_asked() -> None:
    assert not RealClock(spin_s=0.0).precise

    async def main() -> float:
        c = RealClock(spin_s=0.0)
        t = c.now() + 0.002
        await c.sleep_until(t)
        return time.monotonic() - t

    assert asyncio.run(main()) >= 0.0


class _CountingStream:
    """A ByteStream whose Galil answers each line at once, in one piece; counts the calls."""

    def __init__(self) -> None:
        self.writes = self.reads = 0
        self._pending = b""

    async def write(self, data: bytes) -> None:
        self.writes += 1
        if data.startswith(b"TPX"):
            self._pending += b" 314500\r\n::"  # TPX's data, then PA's colon: one burst
        else:
            self._pending += b":" * (data.count(b";") + 1)

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes:
        self.reads += 1
        out, self._pending = self._pending[:n], self._pending[n:]
        return out

    async def aclose(self) -> None:
        return None


def test_the_rail_cycle_is_one_write_and_one_read() -> None:
    """TPX;PA (A.1.2) goes out as one line and, when the Galil answers at once, is read back
    with one read -- no per-command round trips."""
    from daemons.rail.config import RailConfig
    from daemons.rail.driver import RailDriver

    stream = _CountingStream()

    async def opener() -> _CountingStream:
        return stream

    async def main() -> int:
        driver = RailDriver(RailConfig(url="tcp://127.0.0.1:1"), clock=SimClock(), opener=opener)
        driver.stream = stream
        driver.tracking = True
        return await driver.cycle(314600)

    assert run_sim(main()) == 314500
    assert (stream.writes, stream.reads) == (1, 1)
