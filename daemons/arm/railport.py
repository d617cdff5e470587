"""The daemon's Rail port on :class:`~daemons.rail.driver.RailDriver`, never blocking the cycle.

The per-cycle ``TPX;PA`` (A.1.2) is a round trip to the Galil: ~0.4 ms median over TCP to the
emulator here, milliseconds at the p99 on a loaded host, and on the thesis's PCI card a bus
transaction. Awaiting it inside the 2 ms control cycle puts the whole round trip on the
cycle's critical path, after the puck exchange. :class:`PipelinedRail` instead keeps one
exchange in flight:

* ``exchange(target)`` returns the position of the exchange that completed since the last
  call, and sends ``target`` with the next ``TPX;PA``. The position is therefore one cycle
  older than the cycle that uses it (as A.1.2's "both commands in one instance" already makes
  the position and the target belong to different instances), and the target reaches the
  Galil one cycle later.
* If the exchange in flight has not completed by the next cycle (a late reply), the last
  position is returned again and no new target is sent (the Galil keeps its PT target); the
  cycle is counted in :attr:`late`. The driver's own timeout (``rail.cycle_timeout_s``) ends
  an exchange that never completes: that is counted in :attr:`timeouts`, and
  ``max_timeouts`` in a row raise the :class:`~wamcell.errors.LinkTimeout` (the daemon goes
  safe) -- before the driver would reconnect inside the control loop.
* Device and protocol errors (``?`` answers, garbage) raise at the next call, as they would
  have at once.

The first call (no exchange yet) waits for its reply, so the cycle starts from a measured
position.
"""

from __future__ import annotations

import asyncio
import contextlib

from daemons.rail.driver import RailDriver
from wamcell.errors import LinkTimeout


class PipelinedRail:
    """The ``Rail`` port, one ``TPX;PA`` in flight (see module doc)."""

    def __init__(self, driver: RailDriver, *, max_timeouts: int = 2) -> None:
        if max_timeouts < 1:
            raise ValueError(f"max_timeouts must be >= 1, got {max_timeouts}")
        self.driver = driver
        self.max_timeouts = max_timeouts
        self.late = 0       #: cycles that found the exchange still in flight
        self.timeouts = 0   #: exchanges that ended in the driver's timeout
        self._in_a_row = 0
        self._position: float | None = None
        self._flight: asyncio.Task[float] | None = None

    async def start(self) -> None:
        await self.driver.start()

    async def exchange(self, target_m: float) -> float:
        flight = self._flight
        if flight is not None and not flight.done():
            self.late += 1
            assert self._position is not None
            return self._position
        if flight is not None:
            self._flight = None
            self._take(flight)
        if self._position is None:
            self._position = await self.driver.exchange(target_m)
            return self._position
        self._flight = asyncio.ensure_future(self.driver.exchange(target_m))
        return self._position

    def _take(self, flight: asyncio.Task[float]) -> None:
        try:
            self._position = flight.result()
            self._in_a_row = 0
        except LinkTimeout:
            self.timeouts += 1
            self._in_a_row += 1
            if self._in_a_row >= self.max_timeouts:
                raise

    async def stop(self) -> None:
        await self._land()
        await self.driver.safe_stop()

    async def _land(self) -> None:
        """Let the exchange in flight finish (its reply is owed), ignoring how it ended."""
        flight, self._flight = self._flight, None
        if flight is not None:
            with contextlib.suppress(Exception):
                await flight

    async def aclose(self) -> None:
        await self._land()
        await self.driver.aclose()
