"""The periodic loop: exact pacing on simulated time, and the defined answer to late cycles."""

from __future__ import annotations

import asyncio

import pytest

from daemons.loop import PeriodicLoop, Running, Tick
from wamcell.clock import RealClock, SimClock, run_sim
from wamcell.errors import ConfigError


async def _collect(loop: PeriodicLoop, n: int, work: dict[int, float] | None = None) -> list[Tick]:
    ticks = []
    async for tick in loop.ticks(start=0.0):
        ticks.append(tick)
        if work and tick.k in work:
            await asyncio.sleep(work[tick.k])  # simulated compute time
        if len(ticks) == n:
            break
    return ticks


def test_sim_clock_pacing_is_exact() -> None:
    loop = PeriodicLoop(SimClock(), 0.002)
    ticks = run_sim(_collect(loop, 100))
    assert [t.k for t in ticks] == list(range(100))
    assert all(t.wake == t.release == pytest.approx(t.k * 0.002, abs=1e-12) for t in ticks)
    st = loop.stats()
    assert (st.cycles, st.missed, st.overruns) == (99, 0, 0)  # the 100th is still running
    assert st.period.mean == pytest.approx(0.002) and st.period.stdev == pytest.approx(0.0, abs=1e-12)
    assert st.compute.max == 0.0 and st.lateness.max == pytest.approx(0.0, abs=1e-12)


def test_an_overrun_skips_to_the_next_release_point_and_counts_the_missed_ones() -> None:
    loop = PeriodicLoop(SimClock(), 0.002)
    # cycle 5 takes 5 ms: it ends at 15 ms, past release points 6 (12 ms) and 7 (14 ms).
    ticks = run_sim(_collect(loop, 8, work={5: 0.005}))
    assert [t.k for t in ticks] == [0, 1, 2, 3, 4, 5, 8, 9]
    assert ticks[6].release == pytest.approx(0.016)
    st = loop.stats()
    assert (st.overruns, st.missed) == (1, 2)
    assert st.compute.max == pytest.approx(0.005)
    assert st.period.max == pytest.approx(0.006)


def test_compute_within_the_period_is_no_overrun() -> None:
    loop = PeriodicLoop(SimClock(), 0.002)
    ticks = run_sim(_collect(loop, 5, work={1: 0.0019, 2: 0.002}))
    assert [t.k for t in ticks] == [0, 1, 2, 3, 4]
    assert (loop.overruns, loop.missed) == (0, 0)


class StallingClock:
    """A simulated clock whose sleep overshoots once by ``stall`` s (a 27-109 ms stall)."""

    def __init__(self, stall_at: float, stall: float) -> None:
        self.inner = SimClock()
        self.stall_at, self.stall = stall_at, stall

    def now(self) -> float:
        return self.inner.now()

    async def sleep_until(self, t: float) -> None:
        if self.stall_at is not None and t >= self.stall_at:
            t += self.stall
            self.stall_at = float("inf")
        await self.inner.sleep_until(t)


def test_a_stall_in_the_sleep_misses_release_points_without_running_them() -> None:
    loop = PeriodicLoop(StallingClock(stall_at=0.006, stall=0.0271), 0.002)
    ticks = run_sim(_collect(loop, 6))
    # release 3 (6 ms) woke at 33.1 ms: releases 3..16 passed; the next cycle is release 17.
    assert [t.k for t in ticks] == [0, 1, 2, 17, 18, 19]
    assert loop.missed == 14 and loop.overruns == 0  # releases 3..16
    assert all(t.release <= t.wake < t.release + 0.002 for t in ticks)


@pytest.mark.parametrize("period", [0.0005, 0.02, -1.0])
def test_period_out_of_range_is_a_config_error(period: float) -> None:
    with pytest.raises(ConfigError, match="out of range"):
        PeriodicLoop(SimClock(), period)


def test_one_kilohertz_is_allowed() -> None:
    assert PeriodicLoop(SimClock(), 0.001).period_s == 0.001


async def test_real_clock_runs_every_cycle_in_its_slot() -> None:
    loop = PeriodicLoop(RealClock(), 0.002)
    ticks: list[Tick] = []
    async for tick in loop.ticks():
        ticks.append(tick)
        if len(ticks) == 25:
            break
    ks = [t.k for t in ticks]
    assert ks == sorted(set(ks))  # strictly increasing release points
    assert all(t.release <= t.wake < t.release + 0.002 for t in ticks)
    st = loop.stats()
    assert st.cycles == 24 and st.cycles + st.missed + 1 == ks[-1] + 1
    assert st.line().startswith("loop 500 Hz: cycles=24 ")
    assert set(st.as_dict()) >= {"cycles", "missed", "overruns", "period_mean_us", "compute_max_us"}


def test_running_statistics() -> None:
    r = Running()
    for x in (1.0, 2.0, 3.0, 4.0):
        r.add(x)
    s = r.summary()
    assert (s.n, s.min, s.mean, s.max) == (4, 1.0, 2.5, 4.0)
    assert s.stdev == pytest.approx(1.2909944, rel=1e-6)
    assert Running().summary().n == 0
