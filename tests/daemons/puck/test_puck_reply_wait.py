"""The driver's cheap paths on simulated time against its plain paths, bit for bit (the same
frames at the same instants, the same latencies and counts, timeouts at the same deadline):

* the cycle's reply wait (one future and a loop timer, no task per cycle) against the clock's
  own ``sleep_until`` in a task;
* the client listening to an in-memory link (each frame handled as it is delivered) against
  its receiver task reading the link; and the link's end seen the same way by both.
"""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
from can_support import PlainLink
from puck_cell import PERIOD

from daemons.puck import DriverConfig, PuckDriver
from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig, FaultConfig
from wamcell.clock import SimClock, run_sim
from wamcell.errors import LinkClosed
from wamcell.links.base import CanLink
from wamcell.links.memory import MemoryBus


class PlainClock:
    """A SimClock's time and waits behind an object that is not a SimClock: the driver takes
    its plain path (the clock's ``sleep_until`` in a task)."""

    def __init__(self, clock: SimClock) -> None:
        self._clock = clock

    def now(self) -> float:
        return self._clock.now()

    async def sleep_until(self, t: float) -> None:
        await self._clock.sleep_until(t)


FAULTS = [  # after start-up, a late, a lost, a doubled and a bad reply: cycles that end on the timeout
    FaultConfig(kind="delay", puck=2, prop=48, value=0.003, count=3, start_s=0.2),
    FaultConfig(kind="drop", puck=5, prop=48, count=4, start_s=0.3),
    FaultConfig(kind="duplicate", puck=6, count=5, start_s=0.4),
    FaultConfig(kind="corrupt", puck=3, prop=48, byte=1, count=2, start_s=0.5),
]


def _trace(plain: bool = False, plain_link: bool = False) -> dict[str, Any]:
    async def main() -> dict[str, Any]:
        clock = SimClock()
        bus = MemoryBus("wam")
        emu = WamBusEmulator(BusConfig(), bus.attach("emu"), clock)
        frames: list[tuple[float, int, bytes, str]] = []
        bus.add_tap(lambda f, who: frames.append((f.timestamp, f.can_id, f.data, who)))
        task = asyncio.create_task(emu.run())
        host: CanLink = bus.attach("host")
        drv = PuckDriver(PlainLink(host) if plain_link else host, PlainClock(clock) if plain else clock,
                         DriverConfig())
        created: list[str] = []
        loop = asyncio.get_running_loop()
        loop.set_task_factory(lambda lp, coro, **kw: (created.append(coro.__qualname__),  # type: ignore[func-returns-value]
                                                      asyncio.Task(coro, loop=lp, **kw))[1])
        try:
            await drv.start()
            for spec in FAULTS:
                emu.inject(spec)
            created.clear()
            ends, qs = [], []
            t = clock.now()
            tau = np.array([0.5, -0.3, 0.2, 0.1, 0.0, 0.05, -0.02])
            for _ in range(800):
                t = max(t, clock.now()) + PERIOD
                qs.append(await drv.cycle(tau))
                ends.append(clock.now())
                await clock.sleep_until(t)
            s = drv.stats
            return {"frames": frames, "ends": ends, "latencies": list(s.latencies),
                    "q": np.array(qs).tobytes(), "missed": s.missed_cycles, "dup": s.duplicates,
                    "missing": dict(s.missing_replies), "stale": s.stale, "created": list(created),
                    "active": drv.active}
        finally:
            loop.set_task_factory(None)
            await drv.aclose()
            emu.stop()
            await task

    return run_sim(main())


def test_the_sim_wait_is_the_plain_wait() -> None:
    fast, plain = _trace(plain=False), _trace(plain=True)
    assert fast["missed"] > 0 and fast["dup"] > 0 and fast["latencies"]  # the faults did bite
    for key in ("frames", "ends", "latencies", "q", "missed", "dup", "missing", "stale"):
        assert fast[key] == plain[key], key
    # the plain wait runs the clock's sleep in a task each cycle; the sim wait none
    assert plain["created"].count("PuckDriver._time_out") == 800
    assert "PuckDriver._time_out" not in fast["created"]


def test_the_listening_client_is_the_reading_client() -> None:
    fast, plain = _trace(), _trace(plain_link=True)
    assert fast["missed"] > 0 and fast["dup"] > 0 and fast["stale"] > 0
    for key in ("frames", "ends", "latencies", "q", "missed", "dup", "missing", "stale"):
        assert fast[key] == plain[key], key
    assert "PuckClient._receive" not in fast["created"]


def test_the_end_of_the_link_fails_a_listening_client_as_a_reading_one() -> None:
    def run(plain_link: bool) -> tuple[str, str]:
        async def main() -> tuple[str, str]:
            bus = MemoryBus("wam")
            emu = WamBusEmulator(BusConfig(), bus.attach("emu"), SimClock())
            task = asyncio.create_task(emu.run())
            host = bus.attach("host")
            drv = PuckDriver(PlainLink(host) if plain_link else host, SimClock(), DriverConfig())
            drv.client.start()
            pending = asyncio.ensure_future(drv.client.get(30, "STAT", timeout=1.0))  # nobody there
            await asyncio.sleep(0.01)
            await host.aclose()
            try:
                await pending
            except LinkClosed as e:
                got = str(e)
            await asyncio.sleep(0)
            failure = str(drv.client.failure)
            await drv.aclose()
            emu.stop()
            await task
            return got, failure
        return run_sim(main())

    assert run(plain_link=False) == run(plain_link=True)
