"""wamcell.clock.every and sleep_between: the loop sees what it saw of a task that slept.

A step run by ``sleep_between`` and the same step in a task sleeping with
``SimClock.sleep_until`` between calls must interleave identically with everything else on a
SimEventLoop: tasks and plain callbacks at the same times (before and after the step's turn),
steps whose next time has already come (``sleep(0)``), the end (None), a cancel, an error.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import pytest

from wamcell.clock import Clock, SimClock, every, run_sim, sleep_between

Log = list[tuple[Any, ...]]


def _stepper(log: Log, times: list[float]) -> Callable[[], float | None]:
    """Logs each call with the loop's time; then the next of ``times`` (None when used up)."""
    left = list(times)

    def step() -> float | None:
        log.append(("step", asyncio.get_running_loop().time(), len(left)))
        return left.pop(0) if left else None

    return step


async def _as_task(step: Callable[[], float | None], first: float) -> None:
    clock = SimClock()
    t: float | None = first
    while t is not None:
        await clock.sleep_until(t)
        t = step()


def _trace(runner: Callable[[Callable[[], float | None], float], Any], cancel_at: float | None) -> Log:
    async def main() -> Log:
        loop = asyncio.get_running_loop()
        clock = SimClock()
        log: Log = []
        t0 = clock.now()
        # the step's own schedule: the same sums as a device's, a time already past, then done
        times, t = [], t0
        for k in range(25):
            t += 0.001
            times.append(t if k != 7 else t0)
        step = _stepper(log, times)

        def seen(tag: str) -> None:
            log.append((tag, loop.time(), len([e for e in log if e[0] == "step"])))

        async def peer() -> None:
            t = t0
            for k in range(30):
                t += 0.001 if k % 2 else 0.0005
                await clock.sleep_until(t)
                seen("task")
                await asyncio.sleep(0)
                seen("task+1")

        for k in range(1, 30):
            loop.call_at(t0 + 0.001 * k, seen, "timer")
        other = asyncio.ensure_future(peer())
        job = asyncio.ensure_future(runner(step, t0))
        if cancel_at is not None:
            await asyncio.sleep(cancel_at)
            job.cancel()
            seen("cancelled")
        await asyncio.gather(job, return_exceptions=True)
        seen("job done")
        await other
        return log

    return run_sim(main(), start=7.0)


@pytest.mark.parametrize("cancel_at", [None, 0.0105, 0.0])
def test_sleep_between_interleaves_as_the_sleeping_task(cancel_at: float | None) -> None:
    fast, plain = _trace(sleep_between, cancel_at), _trace(_as_task, cancel_at)
    assert fast == plain
    steps = [e for e in plain if e[0] == "step"]
    assert len(steps) == {None: 26, 0.0105: 11, 0.0: 0}[cancel_at]  # to the end; cut at 10.5 ms; none


def test_a_step_that_first_ran_inline_then_sleeps() -> None:
    """The rest loop's form: the first work inline, then ``first`` a period later."""

    async def main() -> list[float]:
        loop = asyncio.get_running_loop()
        seen: list[float] = []

        def step() -> float | None:
            seen.append(loop.time())
            return None if len(seen) == 3 else loop.time() + 0.5

        await sleep_between(step, loop.time() + 0.5)
        return seen

    assert run_sim(main(), start=1.0) == [1.5, 2.0, 2.5]


def test_an_error_in_a_step_is_raised_where_it_is_awaited() -> None:
    def step() -> float | None:
        raise RuntimeError("broken step")

    async def main() -> None:
        await sleep_between(step, asyncio.get_running_loop().time())

    with pytest.raises(RuntimeError, match="broken step"):
        run_sim(main())


class _PlainClock:
    """Simulated time without being a SimClock: ``every`` must take the sleeping loop."""

    def __init__(self) -> None:
        self._sim = SimClock()
        self.sleeps = 0

    def now(self) -> float:
        return self._sim.now()

    async def sleep_until(self, t: float) -> None:
        self.sleeps += 1
        await self._sim.sleep_until(t)


@pytest.mark.parametrize("cancel_at", [None, 0.0105])
def test_every_on_simulated_time_runs_as_the_sleeping_task(cancel_at: float | None) -> None:
    def on_sim(step: Callable[[], float | None], first: float) -> Any:
        return every(SimClock(), step, first)

    assert _trace(on_sim, cancel_at) == _trace(_as_task, cancel_at)


def test_every_on_another_clock_is_the_sleeping_loop() -> None:
    clocks: list[_PlainClock] = []

    def on_plain(step: Callable[[], float | None], first: float) -> Any:
        clocks.append(_PlainClock())
        return every(clocks[-1], step, first)

    assert isinstance(_PlainClock(), Clock)
    assert _trace(on_plain, None) == _trace(_as_task, None)
    assert clocks[0].sleeps == 26  # one sleep_until per step: the clock's own wait, not timers


def test_every_ends_when_the_step_says_none() -> None:
    async def main() -> list[float]:
        clock = _PlainClock()
        seen: list[float] = []

        def step() -> float | None:
            seen.append(clock.now())
            return None if len(seen) == 2 else clock.now() + 0.25

        await every(clock, step, clock.now() + 0.25)
        return seen

    assert run_sim(main(), start=1.0) == [1.25, 1.5]
