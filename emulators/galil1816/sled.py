"""The sled stand-in: a mass on a track with friction and hard stops (a :class:`RailAxis`).

The workcell plant (``emulators.plant``) replaces this with the sled that carries the arm;
until then the Galil emulator runs on this one. Model (SI, track frame of :mod:`.geometry`)::

    m dv/dt = F_motor + F_external - b v - F_c sign(v)

``F_motor`` saturates at ``max_force_n`` (the amplifier/motor limit); Coulomb friction
``F_c`` holds the sled still while the other forces are below it (stiction); the hard stops
at the track ends stop it dead. Integrated semi-implicitly at the caller's step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from emulators.galil1816.geometry import TrackGeometry


@dataclass(frozen=True, slots=True)
class SledParams:
    """Physical parameters of the stand-in sled (with a WAM on it)."""

    mass_kg: float = 150.0  # carriage + WAM + hand (thesis 3.2 gives no figure)
    max_force_n: float = 3000.0  # motor force limit (7 HP motor, thesis 3.2)
    coulomb_n: float = 20.0  # "low-friction track" (thesis 3.2)
    viscous_ns_per_m: float = 50.0


class Sled:
    """A :class:`emulators.physics.RailAxis` with its own physics (``step``)."""

    def __init__(
        self, params: SledParams | None = None, geometry: TrackGeometry | None = None, x0: float = 1.0
    ) -> None:
        self.params = params or SledParams()
        self.geometry = geometry or TrackGeometry()
        if not self.geometry.reverse_stop_m <= x0 <= self.geometry.forward_stop_m:
            raise ValueError(f"x0 = {x0} m is off the track")
        self._x = x0
        self._v = 0.0
        self._force = 0.0
        self.external_force = 0.0  # N, set by a test or the plant (e.g. the arm pushing)

    # --- RailAxis
    def position(self) -> float:
        return self._x

    def velocity(self) -> float:
        return self._v

    def set_force(self, force: float) -> None:
        limit = self.params.max_force_n
        self._force = max(-limit, min(limit, force))

    # --- physics
    @property
    def motor_force(self) -> float:
        return self._force

    def place(self, x: float) -> None:
        """Put the sled at ``x`` at rest (tests, faults)."""
        self._x, self._v = x, 0.0

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds."""
        p = self.params
        drive = self._force + self.external_force
        v = self._v
        if v == 0.0 and abs(drive) <= p.coulomb_n:
            return  # stiction holds
        friction = p.coulomb_n * (math.copysign(1.0, v) if v != 0.0 else math.copysign(1.0, drive))
        v_new = v + (drive - friction - p.viscous_ns_per_m * v) / p.mass_kg * dt
        if v != 0.0 and v_new * v < 0 and abs(drive) <= p.coulomb_n:
            v_new = 0.0  # friction stops it; it cannot reverse it
        x_new = self._x + v_new * dt
        g = self.geometry
        if x_new <= g.reverse_stop_m or x_new >= g.forward_stop_m:
            x_new = min(max(x_new, g.reverse_stop_m), g.forward_stop_m)
            v_new = 0.0
        self._x, self._v = x_new, v_new
