"""Trajectories (thesis A.2): quintic rest-to-rest segments through waypoints with pauses, in
joint space or in Cartesian position + roll-pitch-yaw (A.13), loaded from TOML.

The quintic (A.5) from (P0, V0, A0) at t = 0 to (P1, V1, A1) at t = t_f has

    a0 = P0,  a1 = V0,  a2 = A0/2,
    a3 = (20 (P1 - P0) - (8 V1 + 12 V0) t_f - (3 A0 - A1) t_f²) / (2 t_f³),
    a4 = (30 (P0 - P1) + (14 V1 + 16 V0) t_f + (3 A0 - 2 A1) t_f²) / (2 t_f⁴),
    a5 = (12 (P1 - P0) - 6 (V1 + V0) t_f - (A0 - A1) t_f²) / (2 t_f⁵),

solved from the six boundary conditions. The printed (A.6)-(A.12) contain errors: (A.6) writes
5 a4 t⁵ for 5 a5 t⁴, (A.9) a2 = a1/2 for A0/2, and (A.10)-(A.12) use P2/P1 for P1/P0 and the
coefficients a1, a2 where the boundary accelerations A0, A1 belong. Rest to rest (V = A = 0)
gives the familiar P0 + (P1 - P0)(10 s³ - 15 s⁴ + 6 s⁵), s = t/t_f.

File format (TOML), times in s, Cartesian points ``[x, y, z, roll, pitch, yaw]`` (m, rad)::

    [trajectory]
    kind = "cartesian"          # or "joint" (points are joint angles, rad)
    start = [0.0, 0.0, 0.6, 0.0, 0.0, 0.0]
    initial_pause = 0.0
    [[trajectory.waypoints]]
    to = [0.0, 0.8, 0.0, 0.0, 0.0, 0.0]
    duration = 6.0              # motion time to reach "to"
    pause = 2.0                 # hold there afterwards (optional)
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from controller import frames
from controller.object_pose import ObjectTarget
from wamcell.errors import ConfigError
from wamcell.tomlfile import read_toml

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


def quintic_coefficients(p0: npt.ArrayLike, p1: npt.ArrayLike, tf: float, *,
                         v0: npt.ArrayLike = 0.0, v1: npt.ArrayLike = 0.0,
                         a0: npt.ArrayLike = 0.0, a1: npt.ArrayLike = 0.0) -> Matrix:
    """Coefficients a0..a5 (rows) of (A.5) for every channel (columns), (6, m)."""
    if not tf > 0:
        raise ConfigError("quintic segment needs a duration > 0", key="duration", value=tf,
                          expected="> 0 s")
    P0, P1 = np.atleast_1d(np.asarray(p0, float)), np.atleast_1d(np.asarray(p1, float))
    V0, V1 = np.broadcast_to(v0, P0.shape), np.broadcast_to(v1, P0.shape)
    A0, A1 = np.broadcast_to(a0, P0.shape), np.broadcast_to(a1, P0.shape)
    dp = P1 - P0
    return np.array([
        P0,
        V0,
        A0 / 2.0,
        (20 * dp - (8 * V1 + 12 * V0) * tf - (3 * A0 - A1) * tf**2) / (2 * tf**3),
        (-30 * dp + (14 * V1 + 16 * V0) * tf + (3 * A0 - 2 * A1) * tf**2) / (2 * tf**4),
        (12 * dp - 6 * (V1 + V0) * tf - (A0 - A1) * tf**2) / (2 * tf**5),
    ], dtype=np.float64)


def quintic_eval(coeffs: Matrix, t: float) -> tuple[Vector, Vector, Vector]:
    """Position, velocity and acceleration of (A.5) at time t into the segment."""
    c = coeffs
    p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
    v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
    a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
    return p, v, a


@dataclass(frozen=True, eq=False)
class Waypoint:
    """Move to ``to`` in ``duration`` s (rest to rest), then hold it ``pause`` s."""

    to: Vector
    duration: float
    pause: float = 0.0


@dataclass(frozen=True, eq=False)
class PiecewiseQuintic:
    """Rest-to-rest quintics through waypoints, with pauses, in any number of channels.

    Before t = 0 and after the end the trajectory holds its first/last point.
    """

    starts: tuple[float, ...]
    coeffs: tuple[Matrix, ...]
    end: float

    @classmethod
    def through(cls, start: npt.ArrayLike, waypoints: Sequence[Waypoint],
                initial_pause: float = 0.0) -> PiecewiseQuintic:
        """Build the segments (pauses are constant segments)."""
        if initial_pause < 0 or any(w.pause < 0 for w in waypoints):
            raise ConfigError("pauses must be >= 0 s", key="pause", expected=">= 0")
        here = np.atleast_1d(np.asarray(start, dtype=np.float64))
        starts: list[float] = []
        coeffs: list[Matrix] = []
        t = 0.0

        def hold(point: Vector, length: float) -> None:
            nonlocal t
            if length > 0:
                c = np.zeros((6, point.shape[0]))
                c[0] = point
                starts.append(t)
                coeffs.append(c)
                t += length

        hold(here, initial_pause)
        for wp in waypoints:
            to = np.atleast_1d(np.asarray(wp.to, dtype=np.float64))
            if to.shape != here.shape:
                raise ConfigError("waypoint has the wrong number of coordinates", key="to",
                                  value=wp.to.tolist(), expected=f"{here.shape[0]} numbers")
            starts.append(t)
            coeffs.append(quintic_coefficients(here, to, wp.duration))
            t += wp.duration
            hold(to, wp.pause)
            here = to
        if not coeffs:  # no motion at all: hold the start forever
            starts.append(0.0)
            c = np.zeros((6, here.shape[0]))
            c[0] = here
            coeffs.append(c)
        return cls(tuple(starts), tuple(coeffs), t)

    def sample(self, t: float) -> tuple[Vector, Vector, Vector]:
        """Position, velocity, acceleration at time t (s from the start)."""
        rows = self.sample_rows(t)
        return rows[0], rows[1], rows[2]

    def sample_rows(self, t: float) -> Matrix:
        """[p; v; a] at time t as one (3, m) array: one product of the powers of the segment
        time with the coefficients (cheaper than evaluating the polynomials term by term)."""
        if t >= self.end:
            i, s, rest = len(self.coeffs) - 1, self.end - self.starts[-1], True
        else:
            i = max(bisect.bisect_right(self.starts, t) - 1, 0)
            s, rest = max(t - self.starts[i], 0.0), False
        s2, s3 = s * s, s * s * s
        basis = np.array([
            [1.0, s, s2, s3, s2 * s2, s2 * s3],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] if rest else [0.0, 1.0, 2 * s, 3 * s2, 4 * s3, 5 * s2 * s2],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] if rest else [0.0, 0.0, 2.0, 6 * s, 12 * s2, 20 * s3],
        ])
        return np.asarray(basis @ self.coeffs[i])


@dataclass(frozen=True, eq=False)
class CartesianTrajectory:
    """An object trajectory in [x, y, z, roll, pitch, yaw]; samples are :class:`ObjectTarget`."""

    path: PiecewiseQuintic

    @property
    def duration(self) -> float:
        """End of the last segment, s."""
        return self.path.end

    def sample(self, t: float) -> ObjectTarget:
        """The desired pose (A.13), twist and acceleration at time t, station frame."""
        return self.sample_and_position(t)[0]

    def sample_and_position(self, t: float) -> tuple[ObjectTarget, Vector]:
        """:meth:`sample` and the [x y z roll pitch yaw] position it was made from (the
        ``path.sample(t)[0]`` a caller would compute again), from one evaluation of the path."""
        rows = self.path.sample_rows(t)
        p, v, a = rows.tolist()
        omega, alpha = frames.rpy_rates_to_angular(p[3:], v[3:], a[3:])
        pose = np.empty((4, 4))
        pose[:3, :3] = pin.rpy.rpyToMatrix(p[3], p[4], p[5])
        pose[:3, 3] = rows[0, :3]
        pose[3] = (0.0, 0.0, 0.0, 1.0)
        return ObjectTarget(pose, np.array(v[:3] + omega), np.array(a[:3] + alpha)), rows[0]


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A joint-space trajectory; samples are (q, q̇, q̈)."""

    path: PiecewiseQuintic

    @property
    def duration(self) -> float:
        """End of the last segment, s."""
        return self.path.end

    def sample(self, t: float) -> tuple[Vector, Vector, Vector]:
        """(q, q̇, q̈) at time t."""
        return self.path.sample(t)


def _number(table: Mapping[str, Any], key: str, source: str, default: float | None = None) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{source}: {key} must be a number", source=source, key=key,
                          value=value, expected="a number")
    return float(value)


def _point(value: Any, key: str, source: str, n: int | None) -> Vector:
    ok = isinstance(value, list) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in value)
    if not ok or (n is not None and len(value) != n) or not value:
        raise ConfigError(f"{source}: {key} must be a list of {n or 'some'} numbers",
                          source=source, key=key, value=value, expected=f"{n or 'n'} numbers")
    return np.array(value, dtype=np.float64)


def trajectory_from_mapping(table: Mapping[str, Any], source: str = "<trajectory>"
                            ) -> CartesianTrajectory | JointTrajectory:
    """Build a trajectory from the ``[trajectory]`` table of the file format above."""
    kind = table.get("kind", "cartesian")
    if kind not in ("cartesian", "joint"):
        raise ConfigError(f"{source}: trajectory.kind must be 'cartesian' or 'joint'",
                          source=source, key="trajectory.kind", value=kind,
                          expected="cartesian | joint")
    n = 6 if kind == "cartesian" else None
    start = _point(table.get("start"), "trajectory.start", source, n)
    raw = table.get("waypoints", [])
    if not isinstance(raw, list):
        raise ConfigError(f"{source}: trajectory.waypoints must be an array of tables",
                          source=source, key="trajectory.waypoints", value=raw)
    wps = []
    for i, w in enumerate(raw):
        key = f"trajectory.waypoints[{i}]"
        if not isinstance(w, dict):
            raise ConfigError(f"{source}: {key} must be a table", source=source, key=key, value=w)
        duration = _number(w, "duration", source)
        if not duration > 0:
            raise ConfigError(f"{source}: {key}.duration must be > 0", source=source,
                              key=f"{key}.duration", value=duration, expected="> 0 s")
        pause = _number(w, "pause", source, 0.0)
        if pause < 0:
            raise ConfigError(f"{source}: {key}.pause must be >= 0", source=source,
                              key=f"{key}.pause", value=pause, expected=">= 0 s")
        wps.append(Waypoint(_point(w.get("to"), f"{key}.to", source, len(start)), duration, pause))
    pause0 = _number(table, "initial_pause", source, 0.0)
    path = PiecewiseQuintic.through(start, wps, pause0)
    return CartesianTrajectory(path) if kind == "cartesian" else JointTrajectory(path)


def load_trajectory(path: str | Path) -> CartesianTrajectory | JointTrajectory:
    """Read a trajectory file (TOML, format above)."""
    p = Path(path)
    doc = read_toml(p)
    table = doc.get("trajectory")
    if not isinstance(table, dict):
        raise ConfigError(f"{p}: no [trajectory] table", source=str(p), key="trajectory")
    return trajectory_from_mapping(table, str(p))
