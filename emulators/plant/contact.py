"""Compliant contact bodies of the environment: the corner (experiment 1), the bar (experiment 2).

The object is a pipe: a segment along one axis of {O} with outer radius r. Contacts are
penalty springs with damping, only while penetrating: normal force
f_n = max(0, k·δ + c·δ̇) along the face normal, plus regularised Coulomb friction
-μ·f_n·v_t/sqrt(|v_t|² + v_s²) tangentially. Forces are evaluated from the state at the start
of each substep (explicit); the plant's substep keeps ω·h small for the stiffnesses used
(k = 1e5 N/m on ~2 kg effective mass: ω·h ≈ 0.1 at h = 0.5 ms).

Each body returns the wrench on the object in {S} -- force, and moment about the object
frame origin -- and keeps a :class:`ContactReport` of the last evaluation for ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from emulators.plant.config import BarConfig, CornerConfig
from emulators.plant.geometry import closest_points_segments, rot_z

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ContactReport:
    """The last contact evaluation of one body (ground truth for reports).

    ``force``: total force of the body on the object, {S}, N; ``moment``: its moment about the
    object frame origin, {S}, N·m; ``points``: number of touching points; ``penetration``:
    deepest penetration, m; ``displacement``: how far the body has been pushed from where it
    started, {S}, m (always zero for a fixed body).
    """

    name: str
    force: Vector = field(default_factory=lambda: np.zeros(3))
    moment: Vector = field(default_factory=lambda: np.zeros(3))
    points: int = 0
    penetration: float = 0.0
    displacement: Vector = field(default_factory=lambda: np.zeros(3))


def _point_forces(normals: Matrix, pen: Matrix, vel: Matrix, *, k: float, c: float,
                  mu: float, v_s: float) -> Matrix:
    """Penalty + friction forces on the object at contact points, (n, 3).

    ``normals`` point out of the body into free space (the push direction on the object),
    ``pen`` penetrations (n,), ``vel`` object surface velocities at the points (n, 3).
    """
    vn = np.einsum("ij,ij->i", vel, normals)
    fn = np.maximum(k * pen - c * vn, 0.0)
    vt = vel - vn[:, None] * normals
    speed = np.sqrt(np.einsum("ij,ij->i", vt, vt) + v_s * v_s)
    out: Matrix = fn[:, None] * normals - (mu * fn / speed)[:, None] * vt
    return out


class Corner:
    """The corner of experiment 1, a block that slides on the table when pushed too hard.

    See :class:`~emulators.plant.config.CornerConfig` for geometry and parameters. ``offset``
    is the real corner's offset from its nominal pose (x, y, z, yaw), drawn by the plant.
    The block translates in the table plane only; its stick/slip is integrated with the
    same substep: it stays while |F_h| <= μ_s·N, else slides with kinetic friction μ_k·N and
    sticks again when its velocity would reverse.
    """

    name = "corner"

    def __init__(self, cfg: CornerConfig, offset: tuple[float, float, float, float],
                 radius: float, gravity: float) -> None:
        self.cfg = cfg
        self._r = radius
        self._g = gravity
        self._rot = rot_z(cfg.yaw + offset[3])
        self._origin0 = np.array(cfg.position) + np.array(offset[:3])
        self._shift = np.zeros(2)
        self._vel = np.zeros(2)
        self._push = np.zeros(3)
        self.report = ContactReport(self.name)

    @property
    def origin(self) -> Vector:
        """The corner edge point now, {S}, m."""
        out: Vector = self._origin0 + np.array([self._shift[0], self._shift[1], 0.0])
        return out

    @property
    def rotation(self) -> Matrix:
        """Corner frame axes in {S} (x along the edge, wall normal -y, floor normal +z)."""
        return self._rot.copy()

    def wrench(self, pts: Matrix, center: Vector, v_o: Vector, w: Vector) -> tuple[Vector, Vector]:
        """Wrench on the object from the pipe axis points ``pts`` (n, 3, {S}); see module doc."""
        cfg, r = self.cfg, self._r
        local = (pts - self.origin) @ self._rot
        inside = np.abs(local[:, 0]) <= cfg.half_width
        floor = inside & (local[:, 1] <= r) & (local[:, 1] >= -cfg.depth) \
            & (local[:, 2] < r) & (local[:, 2] > -r)
        wall = inside & (local[:, 2] <= cfg.height) & (local[:, 2] >= -r) \
            & (local[:, 1] > -r) & (local[:, 1] < r)
        n_floor, n_wall = self._rot[:, 2], -self._rot[:, 1]
        normals = np.vstack([np.tile(n_floor, (int(floor.sum()), 1)),
                             np.tile(n_wall, (int(wall.sum()), 1))])
        pen = np.concatenate([r - local[floor, 2], r + local[wall, 1]])
        axis_pts = np.vstack([pts[floor], pts[wall]])
        if pen.size == 0:
            self._push = np.zeros(3)
            self.report = ContactReport(self.name, displacement=self._displacement())
            return np.zeros(3), np.zeros(3)
        cpts = axis_pts - r * normals
        arm = cpts - center
        vel = v_o + np.cross(w, arm)
        f = _point_forces(normals, pen, vel, k=cfg.stiffness, c=cfg.damping, mu=cfg.friction,
                          v_s=cfg.slip_velocity)
        force, moment = f.sum(axis=0), np.cross(arm, f).sum(axis=0)
        self._push = -force
        self.report = ContactReport(self.name, force, moment, int(pen.size), float(pen.max()),
                                    self._displacement())
        return force, moment

    def _displacement(self) -> Vector:
        return np.array([self._shift[0], self._shift[1], 0.0])

    def advance(self, h: float) -> None:
        """Stick/slip of the block over one substep under the last push of the object."""
        cfg = self.cfg
        if not cfg.movable:
            return
        normal = max(cfg.block_mass * self._g - self._push[2], 0.0)
        f_h = self._push[:2]
        speed = math.hypot(self._vel[0], self._vel[1])
        if speed == 0.0:
            mag = math.hypot(f_h[0], f_h[1])
            if mag <= cfg.static_friction * normal:
                return
            fric = -cfg.kinetic_friction * normal * f_h / mag
        else:
            fric = -cfg.kinetic_friction * normal * self._vel / speed
        new_vel = self._vel + h * (f_h + fric) / cfg.block_mass
        if speed > 0.0 and float(new_vel @ self._vel) <= 0.0:
            new_vel = np.zeros(2)
        self._vel = new_vel
        self._shift = self._shift + h * new_vel


class Bar:
    """The stiff vertical bar of experiment 2: a fixed vertical cylinder (see BarConfig)."""

    name = "bar"

    def __init__(self, cfg: BarConfig, radius: float) -> None:
        self.cfg = cfg
        self._r = radius
        x, y = cfg.position
        self._p0 = np.array([x, y, cfg.z_range[0]])
        self._p1 = np.array([x, y, cfg.z_range[1]])
        self.report = ContactReport(self.name)

    def wrench(self, pts: Matrix, center: Vector, v_o: Vector, w: Vector) -> tuple[Vector, Vector]:
        """Wrench on the object; the pipe axis is the segment from ``pts[0]`` to ``pts[-1]``."""
        cfg, r = self.cfg, self._r
        c1, c2 = closest_points_segments(pts[0], pts[-1], self._p0, self._p1)
        d_vec = c1 - c2
        dist = float(np.linalg.norm(d_vec))
        pen = r + cfg.radius - dist
        if pen <= 0.0:
            self.report = ContactReport(self.name)
            return np.zeros(3), np.zeros(3)
        if dist > 1e-9:
            n = d_vec / dist
        else:  # axis through the bar's axis: push horizontally, across the pipe
            across = np.cross(np.array([0.0, 0.0, 1.0]), pts[-1] - pts[0])
            norm = float(np.linalg.norm(across))
            n = across / norm if norm > 1e-12 else np.array([1.0, 0.0, 0.0])
        cpt = c1 - r * n
        arm = cpt - center
        vel = v_o + np.cross(w, arm)
        f = _point_forces(n[None, :], np.array([pen]), vel[None, :], k=cfg.stiffness,
                          c=cfg.damping, mu=cfg.friction, v_s=cfg.slip_velocity)[0]
        moment = np.cross(arm, f)
        self.report = ContactReport(self.name, f, moment, 1, pen)
        return f, moment

    def advance(self, h: float) -> None:
        """The bar is fixed."""
