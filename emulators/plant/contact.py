"""Compliant contact bodies of the environment: the corner (experiment 1), the bar (experiment 2).

The object is a pipe: a segment along one axis of {O} with outer radius r. Contacts are
penalty springs with damping, only while penetrating: normal force
f_n = max(0, k·δ + c·δ̇) along the face normal, plus regularised Coulomb friction
-μ·f_n·v_t/sqrt(|v_t|² + v_s²) tangentially. Forces are evaluated from the state at the start
of each substep (explicit). Stable while ω·h < 2 with ω = sqrt(k/m_eff): k = 1e5 N/m on the
bare pipe (m_eff ≈ 0.7 kg) gives ω·h ≈ 0.2 at h = 0.5 ms (the bar test settles at F/k up to
k = 1e6 N/m and h = 2 ms); the friction's regularisation widens with the normal force so that
it stays stable too (see ``_point_forces``).

Each body returns the wrench on the object in {S} -- force, and moment about the object
frame origin -- and keeps a :class:`ContactReport` of the last evaluation for ground truth.
A broad phase in plain floats (:meth:`near`, on the pipe axis end points) skips the numpy work
while the object is away, which is most of the time; then :meth:`clear` records "no contact".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from controller import fastmath
from emulators.plant.config import BarConfig, CornerConfig
from emulators.plant.geometry import closest_points_segments, rot_z

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]
Point = tuple[float, float, float]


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


_I1, _I2 = np.array([1, 2, 0]), np.array([2, 0, 1])


def _cross(a: Vector, b: Vector) -> Vector:
    """``np.cross(a, b)`` over the last axis of float64 arrays (broadcast): the same products
    and differences per component (a1 b2 - a2 b1, ...), without np.cross's per-call checks
    and axis moves (several µs, every substep in contact). The components are gathered with
    ``take`` on index arrays made once (a list index costs ~2 µs per gather); the difference
    of two C-ordered products is a new C-ordered array, as np.cross's is: a reduction over it
    (``.sum(axis=0)``) then adds in the same order."""
    out: Vector = a.take(_I1, axis=-1) * b.take(_I2, axis=-1) - a.take(_I2, axis=-1) * b.take(_I1, axis=-1)
    return out


_einsum = fastmath.einsum


def _rot_x(a: float) -> Matrix:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> Matrix:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _scalar(x: float) -> Vector:
    """``x`` as a read-only 0-d float64 array: an array operand of the same value and dtype
    as the Python float (the same products), which numpy combines with an array faster."""
    out: Vector = np.array(x, dtype=np.float64)
    out.flags.writeable = False
    return out


_ZERO = _scalar(0.0)
#: the corner's push while cleared: zeros, read-only, one object (``is`` tells it apart)
_NO_PUSH = np.zeros(3)
_NO_PUSH.flags.writeable = False

Scalar = float | Vector  # a float or a 0-d float64 array (see _scalar)


def _point_forces(normals: Matrix, pen: Matrix, vel: Matrix, *, k: Scalar, c: Scalar,
                  mu: Scalar, v_s: Scalar, h_over_m: Scalar) -> Matrix:
    """Penalty + friction forces on the object at contact points, (n, 3).

    ``normals`` point out of the body into free space (the push direction on the object),
    ``pen`` penetrations (n,), ``vel`` object surface velocities at the points (n, 3).
    The friction is explicit; its slope at zero slip, μ·f_n/v_s, would reverse the slip of a
    light body within one substep (the pipe's roll inertia is tiny), so the regularisation
    widens to v_s' = max(v_s, μ·f_n·h/m) with m a lower bound of the object's effective mass
    at a contact point (``h_over_m`` = h/m): stable for any step, exact Coulomb when sliding.
    """
    vn = _einsum("ij,ij->i", vel, normals)
    fn = np.maximum(k * pen - c * vn, _ZERO)
    vt = vel - vn[:, None] * normals
    mu_fn = mu * fn  # once, for both of its uses
    v_reg = np.maximum(v_s, mu_fn * h_over_m)
    speed = np.sqrt(_einsum("ij,ij->i", vt, vt) + v_reg * v_reg)
    out: Matrix = fn[:, None] * normals - (mu_fn / speed)[:, None] * vt
    return out


def effective_mass_bound(mass: float, inertia: tuple[float, float, float], axis: int,
                         reach: float, radius: float) -> float:
    """A lower bound (kg) of the pipe's effective mass for a force at any surface point.

    1/m_eff = 1/m + (r x t)ᵀ I⁻¹ (r x t) for a unit force t at lever r; for a pipe of radius
    R with |r| along the axis <= ``reach``, the axial component of r x t is at most R and the
    transverse ones at most reach + R.
    """
    axial = inertia[axis]
    transverse = min(i for j, i in enumerate(inertia) if j != axis)
    inv = 1.0 / mass + radius**2 / max(axial, 1e-12) + (reach + radius) ** 2 / max(transverse, 1e-12)
    return 1.0 / inv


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
                 pipe: Matrix, radius: float, gravity: float, *, h_over_m: float = 0.0) -> None:
        self.cfg = cfg
        self._h_over_m = h_over_m
        self._pipe, self._ends, self._r = pipe, pipe[[0, -1]], radius
        #: the contact's constants as 0-d arrays (see _scalar): r, k, c, μ, v_s, h/m
        self._r0 = _scalar(radius)
        self._consts = {name: _scalar(x) for name, x in (
            ("k", cfg.stiffness), ("c", cfg.damping), ("mu", cfg.friction),
            ("v_s", cfg.slip_velocity), ("h_over_m", h_over_m))}
        self._g = gravity
        roll, pitch = cfg.tilt_offset
        self._rot = rot_z(cfg.yaw + offset[3]) @ _rot_y(pitch) @ _rot_x(roll)
        self._rows = tuple(tuple(float(x) for x in col) for col in self._rot.T)
        self._origin0 = np.array(cfg.position) + np.array(offset[:3])
        self._floor_n, self._wall_n = self._rot[:, 2].copy(), -self._rot[:, 1]
        self._shift = np.zeros(2)
        self._vel = np.zeros(2)
        self._still = True  # _vel is zeros
        self._push = _NO_PUSH  # cleared: zeros, and the block has nothing to do while still
        #: how many times the block has moved (a key for what depends on its pose)
        self.moves = 0
        self._moved()
        #: (floor points, all points) -> (normals, r·normals), made once: constants
        self._normals: dict[tuple[int, int], tuple[Matrix, Matrix]] = {}
        #: the last evaluation (force, moment, points, penetration); its report is made when
        #: it is read (once per control cycle), not every substep
        self._last: tuple[Vector, Vector, int, float] | None = None
        self._report: ContactReport | None = ContactReport(self.name)

    def _moved(self) -> None:
        """The block's shift changed: the edge point and the displacement, made once."""
        self._origin = self._origin0 + np.array([self._shift[0], self._shift[1], 0.0])
        self._disp = np.array([self._shift[0], self._shift[1], 0.0])
        self._report = None
        #: the edge point as the broad phase reckons it, plain floats (the same float64 sums)
        self._near_origin = (float(self._origin0[0] + self._shift[0]),
                             float(self._origin0[1] + self._shift[1]), float(self._origin0[2]))
        self.moves += 1

    @property
    def report(self) -> ContactReport:
        """The last contact evaluation (see :class:`ContactReport`)."""
        if self._report is None:
            if self._last is None:
                self._report = ContactReport(self.name, displacement=self._disp.copy())
            else:
                force, moment, points, pen = self._last
                self._report = ContactReport(self.name, force, moment, points, pen,
                                             self._disp.copy())
        return self._report

    @property
    def origin(self) -> Vector:
        """The corner edge point now, {S}, m."""
        out: Vector = self._origin.copy()
        return out

    @property
    def rotation(self) -> Matrix:
        """Corner frame axes in {S} (x along the edge, wall normal -y, floor normal +z)."""
        return self._rot.copy()

    def near(self, e0: Point, e1: Point) -> bool:
        """Broad phase, in plain floats: can the pipe axis e0-e1 ({S}) touch a face?

        The axis' bounding box in the corner frame against the floor and wall slabs, each
        grown by the pipe radius. False means no contact for sure (call :meth:`clear`).
        """
        cfg, r = self.cfg, self._r
        ox, oy, oz = self._near_origin
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = self._rows  # corner axes in {S}
        dx, dy, dz = e0[0] - ox, e0[1] - oy, e0[2] - oz
        x0, y0, z0 = ax * dx + ay * dy + az * dz, bx * dx + by * dy + bz * dz, cx * dx + cy * dy + cz * dz
        dx, dy, dz = e1[0] - ox, e1[1] - oy, e1[2] - oz
        x1, y1, z1 = ax * dx + ay * dy + az * dz, bx * dx + by * dy + bz * dz, cx * dx + cy * dy + cz * dz
        hw = cfg.half_width
        if min(x0, x1) > hw or max(x0, x1) < -hw:
            return False
        lo_y, hi_y, lo_z, hi_z = min(y0, y1), max(y0, y1), min(z0, z1), max(z0, z1)
        if hi_y >= -cfg.depth and lo_y <= r and lo_z < r and hi_z > -r:  # the floor
            return True
        return lo_y < r and hi_y > -r and lo_z <= cfg.height and hi_z >= -r  # the wall

    def wrench(self, rot: Matrix, center: Vector, v_o: Vector, w: Vector
               ) -> tuple[Vector, Vector]:
        """Wrench on the object at pose (``rot``, ``center``) moving with (``v_o``, ``w``).

        Which sample points touch is decided on plain floats (comparisons are exact: the same
        points as the array masks), and the penetrations are the same one subtraction or
        addition per point; the rest is the array arithmetic of the plain form, in its order.
        """
        cfg, r = self.cfg, self._r
        pts = center + self._pipe @ rot.T
        local = (pts - self._origin) @ self._rot
        hw, depth, height, neg_r = cfg.half_width, -cfg.depth, cfg.height, -r
        floor: list[int] = []
        wall: list[int] = []
        pen_f: list[float] = []
        pen_w: list[float] = []
        for i, (lx, ly, lz) in enumerate(local.tolist()):
            if abs(lx) <= hw:
                if ly <= r and ly >= depth and lz < r and lz > neg_r:
                    floor.append(i)
                    pen_f.append(r - lz)
                if lz <= height and lz >= neg_r and ly > neg_r and ly < r:
                    wall.append(i)
                    pen_w.append(r + ly)
        n_f = len(floor)
        n = n_f + len(wall)
        if n == 0:
            return self._no_contact()
        made = self._normals.get((n_f, n))
        if made is None:
            normals = np.empty((n, 3))
            normals[:n_f], normals[n_f:] = self._floor_n, self._wall_n
            made = self._normals[(n_f, n)] = (normals, self._r0 * normals)
            for a in made:
                a.flags.writeable = False
        normals, r_normals = made
        pens = pen_f + pen_w
        pen = np.array(pens)
        cpts = pts.take(floor + wall, axis=0) - r_normals
        arm = cpts - center
        vel = v_o + _cross(w, arm)
        f = _point_forces(normals, pen, vel, **self._consts)
        force, moment = f.sum(axis=0), _cross(arm, f).sum(axis=0)
        self._push = -force
        self._last = (force, moment, n, max(pens))
        self._report = None
        return force, moment

    def clear(self) -> None:
        """No contact this substep."""
        if self._last is not None:
            self._push = _NO_PUSH
            self._last = None
            self._report = None

    def _no_contact(self) -> tuple[Vector, Vector]:
        self.clear()
        return np.zeros(3), np.zeros(3)

    def advance(self, h: float) -> None:
        """Stick/slip of the block over one substep under the last push of the object."""
        cfg = self.cfg
        if not cfg.movable:
            return
        if self._still and self._push is _NO_PUSH:  # at rest and cleared: nothing to reckon
            return
        speed = math.hypot(self._vel[0], self._vel[1])
        push = self._push
        if speed == 0.0 and not (push[0] or push[1] or push[2]):  # push.any(), on floats
            return
        normal = max(cfg.block_mass * self._g - self._push[2], 0.0)
        if cfg.breakaway > 0.0:
            hold, slide = cfg.breakaway, cfg.sliding
        else:
            hold, slide = cfg.static_friction * normal, cfg.kinetic_friction * normal
        f_h = self._push[:2]
        if speed == 0.0:
            mag = math.hypot(f_h[0], f_h[1])
            if mag <= hold:
                return
            fric = -slide * f_h / mag
        else:
            fric = -slide * self._vel / speed
        new_vel = self._vel + h * (f_h + fric) / cfg.block_mass
        if speed > 0.0 and float(new_vel @ self._vel) <= 0.0:
            new_vel = np.zeros(2)
        self._vel = new_vel
        self._still = not (new_vel[0] or new_vel[1])  # hypot(vel) == 0.0 exactly when both are
        self._shift = self._shift + h * new_vel
        self._moved()


class Bar:
    """The stiff vertical bar of experiment 2: a fixed vertical cylinder (see BarConfig)."""

    name = "bar"

    def __init__(self, cfg: BarConfig, pipe: Matrix, radius: float, *, h_over_m: float = 0.0
                 ) -> None:
        self.cfg = cfg
        self._h_over_m = h_over_m
        self._ends, self._r = pipe[[0, -1]], radius
        x, y = cfg.position
        self._p0 = np.array([x, y, cfg.z_range[0]])
        self._p1 = np.array([x, y, cfg.z_range[1]])
        self.report = ContactReport(self.name)

    def wrench(self, rot: Matrix, center: Vector, v_o: Vector, w: Vector
               ) -> tuple[Vector, Vector]:
        """Wrench on the object at pose (``rot``, ``center``) moving with (``v_o``, ``w``)."""
        cfg, r = self.cfg, self._r
        pts = center + self._ends @ rot.T
        c1, c2 = closest_points_segments(pts[0], pts[-1], self._p0, self._p1)
        d_vec = c1 - c2
        dist = float(np.linalg.norm(d_vec))
        pen = r + cfg.radius - dist
        if pen <= 0.0:
            return self._no_contact()
        if dist > 1e-9:
            n = d_vec / dist
        else:  # axis through the bar's axis: push horizontally, across the pipe
            across = np.cross(np.array([0.0, 0.0, 1.0]), pts[-1] - pts[0])
            norm = float(np.linalg.norm(across))
            n = across / norm if norm > 1e-12 else np.array([1.0, 0.0, 0.0])
        cpt = c1 - r * n
        arm = cpt - center
        vel = v_o + _cross(w, arm)
        f = _point_forces(n[None, :], np.array([pen]), vel[None, :], k=cfg.stiffness,
                          c=cfg.damping, mu=cfg.friction, v_s=cfg.slip_velocity,
                          h_over_m=self._h_over_m)[0]
        moment = _cross(arm, f)
        self.report = ContactReport(self.name, f, moment, 1, pen)
        return f, moment

    def near(self, e0: Point, e1: Point) -> bool:
        """Broad phase, in plain floats: is the pipe axis e0-e1 within reach of the bar?

        Its z range against the bar's, and the horizontal distance of the bar axis from the
        axis' projection, both grown by the two radii.
        """
        cfg, reach = self.cfg, self._r + self.cfg.radius
        if min(e0[2], e1[2]) > cfg.z_range[1] + reach or max(e0[2], e1[2]) < cfg.z_range[0] - reach:
            return False
        bx, by = cfg.position
        dx, dy = e1[0] - e0[0], e1[1] - e0[1]
        wx, wy = bx - e0[0], by - e0[1]
        ll = dx * dx + dy * dy
        t = 0.0 if ll < 1e-18 else min(max((wx * dx + wy * dy) / ll, 0.0), 1.0)
        return math.hypot(wx - t * dx, wy - t * dy) <= reach

    def clear(self) -> None:
        """No contact this substep."""
        if self.report.points:
            self.report = ContactReport(self.name)

    def _no_contact(self) -> tuple[Vector, Vector]:
        self.clear()
        return np.zeros(3), np.zeros(3)

    def advance(self, h: float) -> None:
        """The bar is fixed."""
