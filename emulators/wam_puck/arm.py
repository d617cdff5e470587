"""The arm behind one emulated bus: the plant seen through the drive ratios.

:class:`ArmModel` turns the plant's joint angles into exact motor counts (``j2pp·q``, for
the pucks' encoders) and the pucks' motor torques into joint torques (``j2mpᵀ·τm``, (A.1)).
If it owns the plant (the stand-in), it advances it lazily on a fixed grid of
``physics_dt_s`` steps up to the current time, so a simulated-time run is deterministic;
an external plant (``emulators.plant``) is stepped by its owner and only gets torques.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from emulators.physics import JointPlant
from emulators.wam_puck.motor import MotorPuck
from emulators.wam_puck.plant import Steppable
from wamcell.errors import ConfigError
from wamcell.transmission import Transmission


class _Axis:
    """Motor ``i`` of the plant (implements ``MotorAxis``)."""

    def __init__(self, arm: ArmModel, i: int) -> None:
        self._arm, self._i = arm, i

    def counts(self) -> float:
        return float(self._arm.motor_counts()[self._i])

    def velocity(self) -> float:
        return float(self._arm.motor_velocities()[self._i])

    def joint_angle(self) -> float:
        return float(self._arm.plant.joint_positions()[self._i])


class ArmModel:
    def __init__(self, plant: JointPlant, tr: Transmission, *, own_plant: bool, dt: float) -> None:
        if own_plant and not isinstance(plant, Steppable):
            raise ConfigError("own_plant needs a plant with step(dt)", key="plant")
        self.plant = plant
        self.transmission = tr
        self.own_plant = own_plant
        self.dt = dt
        self.motors: Sequence[MotorPuck] = ()
        self._step = plant.step if isinstance(plant, Steppable) else None
        self.t = 0.0
        #: the step (``t``) the counts and the velocities were read at (each when first asked)
        self._cache_t = math.nan
        self._velocities_t = math.nan
        self._counts = np.zeros(tr.dof)
        self._velocities = np.zeros(tr.dof)
        self._dirty = True
        self._applied: list[float] | None = None  # motor torques last set on an external plant

    def reading_time(self) -> float:
        """The time the motor counts refer to, s: the plant's own time for an external plant
        that has one (``ArmPort.time``), else this model's step grid. Only differences count."""
        t = getattr(self.plant, "time", None)
        return self.t if self.own_plant or not isinstance(t, float) else t

    def axis(self, i: int) -> _Axis:
        return _Axis(self, i)

    def motor_counts(self) -> np.ndarray:
        """Exact motor encoder counts, j2pp·q (cached per physics step)."""
        if self.t != self._cache_t:
            self._counts = self.transmission.motor_counts(self.plant.joint_positions())
            self._cache_t = self.t
        return self._counts

    def motor_velocities(self) -> np.ndarray:
        """Motor velocities, counts/s (cached per physics step; read only when asked: a
        position reply needs none, the plant's state is one per step)."""
        if self.t != self._velocities_t:
            self._velocities = self.transmission.j2pp @ self.plant.joint_velocities()
            self._velocities_t = self.t
        return self._velocities

    def torques_vary(self) -> bool:
        """Whether a motor's torque follows the plant's state (it brakes or servos), so it may
        change between bus events; otherwise only the events that call :meth:`torques_changed`
        (commands, SETs, wake-ups, safety changes) change it."""
        return any(m.state_dependent for m in self.motors)

    def torques_changed(self) -> None:
        """A puck's torque output may have changed: applied at the next physics step when we
        own the plant, at once for an external one."""
        if self.own_plant:
            self._dirty = True
        else:
            self.apply_torques()

    def apply_torques(self) -> None:
        self._dirty = False
        tau_m = [m.motor_torque() for m in self.motors]
        if not self.own_plant and tau_m == self._applied:
            return  # the external plant holds these torques already: setting them is a no-op
        self.plant.set_joint_torques(self.transmission.j2mp.T @ np.array(tau_m))
        self._applied = tau_m

    def advance(self, now: float) -> None:
        """Bring the owned plant up to ``now`` on the fixed step grid.

        The plant lags real time by less than one step (the sensors sample it at the last
        grid point), which keeps the integration independent of how frames fall in time.
        """
        if not self.own_plant:
            self.t = now
            self._cache_t = self._velocities_t = math.nan
            return
        step = self._step
        assert step is not None
        dt = self.dt
        n = math.floor((now - self.t) / dt + 1e-9)
        if n <= 0:
            return
        # torques depend on the state only when a puck brakes or servos; otherwise they are
        # constant between bus events and are set once
        varying = any(m.state_dependent for m in self.motors)
        if not varying and self._dirty:
            self.apply_torques()
        for _ in range(n):
            if varying:
                self.apply_torques()
                for m in self.motors:
                    m.step(dt)
            step(dt)
            self.t += dt
            self._cache_t = self._velocities_t = math.nan  # the servos read the new state next step
