"""Ground truth of the plant for reports: a frozen snapshot and the internal-force maths.

Internal forces (thesis 4.2.1: "the majority reside in the system nullspace: internal object
forces"): with grasp wrenches f = [f_1; m_1; f_2; m_2] (hand on object, {S}, each at its grasp
point p_i) and the grasp matrix W = [[I, 0, I, 0], [[p_1 - p_o]x, I, [p_2 - p_o]x, I]] mapping
them to the net object wrench at the object origin p_o, the internal part is
f_int = (I - W⁺W)·f: the wrenches that cancel on the object and only strain it.
The squeeze force is its scalar summary along the grasp line u = (p_2 - p_1)/|p_2 - p_1|:
½·(f_int,1 - f_int,2)·u, positive when the hands push the object together, negative when they pull.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from controller import fastmath
from emulators.plant.contact import ContactReport
from emulators.plant.geometry import skew

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlantTruth:
    """One instant of ground truth (station frame {S}, SI units).

    ``object_pose``: 4x4 pose of {O}; ``object_twist``: (v of the {O} origin, ω), {S} axes;
    ``contact_wrench``: total force of the environment on the object and its moment about
    the {O} origin; ``contacts``: per body; ``grasp_wrenches``: per hand, wrench of the hand on
    the object at its grasp point (zeros while open); ``internal_wrench``: the 12-vector
    (I - W⁺W)·f (zeros unless two hands hold); ``squeeze_force``: N, see module doc;
    ``constraint_drift``: largest grasp/stand constraint error, m or rad.
    """

    time: float
    object_pose: Matrix
    object_twist: Vector
    contact_wrench: Vector
    contacts: tuple[ContactReport, ...]
    grasp_wrenches: tuple[Vector, ...]
    grasp_engaged: tuple[bool, ...]
    stand_holds: bool
    internal_wrench: Vector
    squeeze_force: float
    constraint_drift: float


class TruthSample(NamedTuple):
    """The fields of :class:`PlantTruth` a per-cycle telemetry record needs (same meaning)."""

    time: float
    object_pose: Matrix
    contact_wrench: Vector
    internal_wrench: Vector
    contacts: tuple[ContactReport, ...]


def pinv(a: Matrix) -> Matrix:
    """``numpy.linalg.pinv(a)`` of a real 2-D float64 matrix (default rcond): its very steps on
    the gufunc its svd calls (:func:`controller.fastmath.svd`), so the same numbers with less
    overhead per call (a truth record each control cycle); the public function where the SVD
    fails."""
    if a.dtype != np.float64 or a.ndim != 2 or 0 in a.shape:
        return np.asarray(np.linalg.pinv(a))  # pragma: no cover - other shapes
    u, s, vt = fastmath.svd(a.conjugate())
    sv = s.tolist()
    if not math.isfinite(sum(sv)):
        return np.asarray(np.linalg.pinv(a))  # raises where the SVD did not converge
    # the usual case, full rank: numpy's cutoff (rcond times the largest value, one float64
    # product) on plain floats, every value above it, so 1/s everywhere (division is exact-
    # rounded, with or without ``where``)
    cut = 1e-15 * max(sv)
    if min(sv) > cut:
        np.divide(1, s, out=s)
        return np.asarray(np.matmul(vt.T, np.multiply(s[..., np.newaxis], u.T)))
    # numpy's steps on a 2-D matrix with fewer wrappers: amax's C call, the rcond product as a
    # float64 product (NEP 50: the same multiply), .T for np.transpose (the same views), and
    # the zeroing of the small singular values only where there is one
    top = np.maximum.reduce(s, axis=-1, keepdims=True)
    large = s > 1e-15 * top
    s = np.divide(1, s, where=large, out=s)
    if not np.logical_and.reduce(large):
        s[~large] = 0
    return np.asarray(np.matmul(vt.T, np.multiply(s[..., np.newaxis], u.T)))


def grasp_matrix(p_o: Vector, points: Sequence[Vector]) -> Matrix:
    """W (6 x 6n): hand wrenches at ``points`` ({S}) to the net wrench at ``p_o``."""
    blocks = []
    for p in points:
        b = np.eye(6)
        b[3:, :3] = skew(p - p_o)
        blocks.append(b)
    return np.hstack(blocks)


def internal_forces(p_o: Vector, p_1: Vector, p_2: Vector, f: Vector) -> Vector:
    """(I - W⁺W)·f for two grasps at ``p_1``, ``p_2`` ({S}, m) and the 12-vector ``f`` of their
    wrenches: :func:`internal_wrench`'s first result without its squeeze force (a truth record
    each control cycle needs only this). W is filled in a copy of its constant part, not built
    from two ``eye(6)``, two ``skew`` and an ``hstack``: the same entries, so the same numbers."""
    w = _W_TWO.copy()
    x, y, z = (p_1 - p_o).tolist()
    u, v, t = (p_2 - p_o).tolist()
    # skew(p_1 - p_o) and skew(p_2 - p_o) off their diagonals (the zeros are the copy's)
    w.put(_SKEW_AT, (-z, y, z, -x, -y, x, -t, v, t, -u, -v, u))
    out: Vector = f - pinv(w) @ (w @ f)
    return out


#: the constant part of a two-grasp W: its identity blocks
_W_TWO = np.hstack([np.eye(6), np.eye(6)])
#: flat indices in a 6 x 12 W of the off-diagonal entries of its two skew blocks, row by row
_SKEW_AT = np.array([12 * r + c for b in (0, 6) for r, cs in ((3, (1, 2)), (4, (0, 2)), (5, (0, 1)))
                     for c in (b + cs[0], b + cs[1])])


def internal_wrench(p_o: Vector, points: Sequence[Vector | None],
                    wrenches: Sequence[Vector]) -> tuple[Vector, float]:
    """(I - W⁺W)·f and the squeeze force for two grasps; zeros unless both are engaged."""
    n = len(wrenches)
    if n != 2 or any(p is None for p in points):
        return np.zeros(6 * n), 0.0
    pts = [p for p in points if p is not None]
    w = grasp_matrix(p_o, pts)
    f = np.concatenate(list(wrenches))
    f_int = f - pinv(w) @ (w @ f)
    line = pts[1] - pts[0]
    length = float(np.linalg.norm(line))
    squeeze = 0.0 if length < 1e-9 else float(0.5 * (f_int[0:3] - f_int[6:9]) @ (line / length))
    return f_int, squeeze
