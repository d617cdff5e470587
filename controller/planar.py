"""The 2-D cooperative impedance law of thesis 4.1.1: two planar RR arms, one object, (4.1)-(4.3).

Geometry: arm i has its base at ``(base_x[i], 0)`` of {S}, links ``l1, l2``, joints about z;
tool position ``p = b + l1 [c1, s1] + l2 [c12, s12]``. The object pose is computed from the two
tool positions (4.1): ``X = [(x_R + x_L)/2, (y_R + y_L)/2, atan2(y_R - y_L, x_R - x_L)]``.

Grasp matrix (4.2): the hands impart forces only, ``W = [[1, 0, 1, 0], [0, 1, 0, 1],
[-p1y, p1x, -p2y, p2x]]`` with the grasp vectors p_i rotated into {S}. The law (4.3) with the
desired inertia equal to the actual and no object dynamics: ``F_cmd = W⁺ (K_v Ė + K_p E)``,
``E = X_des - X``. The thesis prints ``-W⁺(...)``; with E = X_des - X that pushes away from the
target (the sign slip of (2.2)/(2.9), see :mod:`controller`), so the restoring sign is used.
Joint torques: ``τ_i = J_iᵀ f_i`` (the planar cell lies in a horizontal plane: no gravity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PlanarArm:
    """One RR arm: base x on {S}, link lengths, m."""

    base_x: float
    l1: float
    l2: float

    def tool(self, q: Vector) -> Vector:
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
        return np.array([self.base_x + self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12])

    def jacobian(self, q: Vector) -> Matrix:
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        return np.array([[-self.l1 * s1 - self.l2 * s12, -self.l2 * s12],
                         [self.l1 * c1 + self.l2 * c12, self.l2 * c12]])


def object_pose(p_left: Vector, p_right: Vector) -> Vector:
    """(4.1): [x, y, θ] of the object from the two tool positions."""
    d = p_right - p_left
    return np.array([(p_left[0] + p_right[0]) / 2, (p_left[1] + p_right[1]) / 2, math.atan2(d[1], d[0])])


def object_rate(p_left: Vector, p_right: Vector, v_left: Vector, v_right: Vector) -> Vector:
    """Time derivative of (4.1)."""
    d, dv = p_right - p_left, v_right - v_left
    r2 = float(d @ d)
    return np.array([(v_left[0] + v_right[0]) / 2, (v_left[1] + v_right[1]) / 2,
                     (d[0] * dv[1] - d[1] * dv[0]) / r2])


def grasp_matrix(theta: float, p1: Vector, p2: Vector) -> Matrix:
    """(4.2) with the object-frame grasp vectors p1, p2 rotated by θ into {S}."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    a, b = rot @ p1, rot @ p2
    return np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [-a[1], a[0], -b[1], b[0]]])


@dataclass(frozen=True, eq=False)
class PlanarStep:
    """One step's result: torques per arm (2,) each, and what telemetry needs."""

    tau_left: Vector
    tau_right: Vector
    x: Vector        #: [x, y, θ]
    xd: Vector
    error: Vector    #: X_des - X
    error_rate: Vector
    stiffness_force: Vector  #: K_p E, [N, N, N·m]
    object_force: Vector     #: K_v Ė + K_p E


def planar_step(arms: tuple[PlanarArm, PlanarArm], q: tuple[Vector, Vector],
                qd: tuple[Vector, Vector], *, x_des: Vector, xd_des: Vector, kp: Vector, kv: Vector,
                grasp: tuple[Vector, Vector]) -> PlanarStep:
    """(4.1)-(4.3) for both arms at once (the 2-D cell had one controller)."""
    pl, pr = arms[0].tool(q[0]), arms[1].tool(q[1])
    jl, jr = arms[0].jacobian(q[0]), arms[1].jacobian(q[1])
    x = object_pose(pl, pr)
    xd = object_rate(pl, pr, jl @ qd[0], jr @ qd[1])
    e = x_des - x
    e[2] = math.remainder(e[2], 2 * math.pi)
    ed = xd_des - xd
    f_k = kp * e
    f_obj = kv * ed + f_k
    w = grasp_matrix(float(x[2]), grasp[0], grasp[1])
    wwt = w @ w.T
    if not np.linalg.cond(wwt) < 1e10:
        raise ControlError("planar grasp matrix lost rank")
    f_cmd = w.T @ np.linalg.solve(wwt, f_obj)  # (2.16): W⁺ = Wᵀ (W Wᵀ)⁻¹
    return PlanarStep(jl.T @ f_cmd[:2], jr.T @ f_cmd[2:], x, xd, e, ed, f_k, f_obj)
