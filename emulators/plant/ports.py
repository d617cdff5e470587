"""The plant as the emulators see it: per arm a :class:`~emulators.physics.JointPlant` for the
pucks and a :class:`~emulators.physics.RailAxis` for the Galil servo, plus an async task that
keeps the plant moving on a :class:`~wamcell.clock.Clock`.

Each port call first syncs the plant to the attached clock (see :meth:`Plant.sync`), so an
input set at time t acts from the last substep boundary <= t and a reading at time t is the
state at that boundary, no matter when the stepping task last ran.
"""

from __future__ import annotations

import asyncio

import numpy as np
import numpy.typing as npt

from emulators.plant.plant import Plant
from wamcell.clock import Clock

Vector = npt.NDArray[np.float64]


class ArmPort:
    """One arm's joints (JointPlant): angles as the encoders see them, torques in N·m."""

    def __init__(self, plant: Plant, arm: int) -> None:
        self._plant, self._arm = plant, arm
        self.dof: int = plant.cell.arms[arm].dof

    def joint_positions(self) -> Vector:
        self._plant.sync()
        return self._plant.joint_positions(self._arm)

    def joint_velocities(self) -> Vector:
        self._plant.sync()
        return self._plant.joint_velocities(self._arm)

    def set_joint_torques(self, tau: Vector) -> None:
        self._plant.sync()
        self._plant.set_joint_torques(self._arm, tau)


class RailPort:
    """One arm's sled (RailAxis): position from the index mark, m; motor force, N."""

    def __init__(self, plant: Plant, arm: int) -> None:
        self._plant, self._arm = plant, arm

    def position(self) -> float:
        self._plant.sync()
        return self._plant.rail_position(self._arm)

    def velocity(self) -> float:
        self._plant.sync()
        return self._plant.rail_velocity(self._arm)

    def set_force(self, force: float) -> None:
        self._plant.sync()
        self._plant.set_rail_force(self._arm, force)


def ports(plant: Plant) -> dict[str, tuple[ArmPort, RailPort | None]]:
    """The device ports by arm name (``"left"``, ``"right"``); rail None for an arm without."""
    return {a.name: (ArmPort(plant, i), RailPort(plant, i) if a.has_rail else None)
            for i, a in enumerate(plant.cell.arms)}


async def run_plant(plant: Plant, clock: Clock, period: float,
                    started: asyncio.Event | None = None) -> None:
    """Attach ``plant`` to ``clock`` and advance it every ``period`` s until cancelled.

    ``started`` (if given) is set once the plant follows the clock, so devices may start.
    Under :class:`~wamcell.clock.SimEventLoop` the run is deterministic.
    """
    plant.attach_clock(clock.now)
    if started is not None:
        started.set()
    t = clock.now()
    while True:
        t += period
        await clock.sleep_until(t)
        plant.sync()
