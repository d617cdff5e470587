"""Adapters from the real drivers to the daemon's ports (``daemons.arm.ports``)."""

from __future__ import annotations

import contextlib

import numpy as np

from daemons.arm.ports import Vector
from daemons.puck.driver import PuckDriver
from wamcell.errors import WamcellError
from wamcell.protocols.puck import make_wam_torques


class DriverPucks:
    """The ``Pucks`` port on :class:`~daemons.puck.driver.PuckDriver`.

    The driver's cycle is "positions in, torques out" in one call (GET P, the replies, then the
    packed torques it is given). The daemon computes its torques *from* those positions, so
    :meth:`read_positions` runs the driver's cycle with the torques already in force (sent
    again, unchanged) and :meth:`send_torques` puts the new ones on the bus at once -- the
    torques act within the same 2 ms cycle instead of one cycle later. Torques stay zero
    unless the safety puck is ACTIVE (thesis A.1.1), as in the driver.
    """

    def __init__(self, driver: PuckDriver) -> None:
        self.driver = driver
        self._tau = np.zeros(7)

    async def start(self) -> None:
        await self.driver.start()

    async def read_positions(self) -> Vector:
        return np.asarray(await self.driver.cycle(self._tau), dtype=np.float64)

    async def send_torques(self, tau: Vector) -> None:
        self._tau = np.asarray(tau, dtype=np.float64)
        if not self.driver.active:
            return
        for frame in make_wam_torques(list(self.driver.transmission.puck_torques(self._tau))):
            await self.driver.client.send(frame)

    async def idle(self) -> None:
        self._tau = np.zeros(7)
        try:
            for frame in make_wam_torques([0.0] * 7):
                await self.driver.client.send(frame)
        finally:
            with contextlib.suppress(WamcellError):
                await self.driver.aclose()
