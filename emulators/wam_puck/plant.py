"""A stand-in for the workcell plant: independent joints with inertia and viscous friction.

Implements :class:`emulators.physics.JointPlant` (read by the puck emulator) plus ``step``,
so the emulator can advance it when it owns it. No gravity and no coupling between joints:
enough to close a loop through the pucks until ``emulators.plant`` is attached instead.

Per joint i: J_i q̈_i = τ_i - b_i q̇_i, integrated with semi-implicit Euler.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from emulators.physics import Vector


@runtime_checkable
class Steppable(Protocol):
    def step(self, dt: float) -> None:
        """Advance the physics by ``dt`` seconds with the torques last set."""
        ...


class InertiaPlant:
    """``dof`` independent joints: inertia (kg·m²), damping (N·m·s/rad), start angles (rad)."""

    def __init__(self, q0: Sequence[float], inertia: Sequence[float], damping: Sequence[float]) -> None:
        self.dof = len(q0)
        self._q = np.array(q0, dtype=np.float64)
        self._qd = np.zeros(self.dof)
        self._tau = np.zeros(self.dof)
        self._inertia = np.array(inertia, dtype=np.float64)
        self._damping = np.array(damping, dtype=np.float64)
        if self._inertia.shape != (self.dof,) or self._damping.shape != (self.dof,):
            raise ValueError("inertia and damping need one value per joint")
        self.time = 0.0

    def joint_positions(self) -> Vector:
        return self._q.copy()

    def joint_velocities(self) -> Vector:
        return self._qd.copy()

    def set_joint_torques(self, tau: Vector) -> None:
        t = np.asarray(tau, dtype=np.float64)
        if t.shape != (self.dof,) or not np.all(np.isfinite(t)):
            raise ValueError(f"joint torques must be {self.dof} finite values, got {t!r}")
        self._tau = t.copy()

    def step(self, dt: float) -> None:
        # implicit in the damping term, so large b·dt/J stays stable
        self._qd = (self._qd + dt * self._tau / self._inertia) / (1.0 + dt * self._damping / self._inertia)
        self._q = self._q + dt * self._qd
        self.time += dt

    def place(self, q: Sequence[float], qd: Sequence[float] | None = None) -> None:
        """Move the joints (tests, scenario set-up)."""
        self._q = np.array(q, dtype=np.float64)
        self._qd = np.zeros(self.dof) if qd is None else np.array(qd, dtype=np.float64)
