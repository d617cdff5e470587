"""The kinematic Hessian and joint accelerations (thesis B.4).

For revolute joints with a geometric Jacobian whose columns are ``[a_j × (p_e - p_j); a_j]``
(B.26, base axes, tool point p_e), the derivative of column j with respect to q_i is

* linear part:  ``a_i × J_v,j`` if i <= j, else ``a_j × J_v,i``;
* angular part: ``a_i × a_j``   if i <  j, else 0.

(B.25)/(B.27) print the i <= j case for every pair; for i > j joint i moves only the end point,
not joint j's axis, which gives the second form (Hourtash 2005, the thesis's [21]). A prismatic
rail before the arm changes none of the columns (it translates the whole arm), so the 8-DOF
Jacobian derivative is ``[0, J̇]``.

(B.23) prints ``q̈ = J⁻¹ J̇ q̇``; differentiating ẋ = J q̇ gives ``ẍ = J q̈ + J̇ q̇``, so the joint
accelerations that realise a task acceleration ẍ are ``q̈ = J⁺ (ẍ - J̇ q̇)`` (minimum norm for
the redundant arm), which is what :func:`joint_accelerations` computes; the thesis's form is
the ẍ = 0 case with the sign lost.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from controller import fastmath
from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])
# flat positions of the skew matrix entries: [a]x = [[0, -a2, a1], [a2, 0, -a0], [-a1, a0, 0]]
_SKEW_POS = np.array([7, 2, 3, 5, 6, 1])  # +a0 at 7, +a1 at 2, +a2 at 3; -a0 at 5, -a1 at 6, -a2 at 1


def _cross_rows(a: Matrix, b: Matrix) -> Matrix:
    """Cross product over the last axis (cheaper than np.cross for small arrays)."""
    return np.asarray(a[..., _I1] * b[..., _I2] - a[..., _I2] * b[..., _I1])


def _skews(axes: Matrix) -> Matrix:
    """[a_i]x for every row a_i of an (n, 3) array, (n, 3, 3)."""
    n = axes.shape[0]
    s = np.zeros((n, 9))
    s[:, _SKEW_POS] = np.concatenate((axes, -axes), axis=1)
    return s.reshape(n, 3, 3)


def kinematic_hessian(j: Matrix) -> Matrix:
    """H[i, :, k] = ∂J[:, k]/∂q_i for an all-revolute geometric Jacobian (6, n): (n, 6, n)."""
    upper, strict = _masks(j.shape[1])
    skews = _skews(j[3:].T)
    c_lin = skews @ j[:3]  # [i, :, k] = a_i × J_v,k
    c_ang = skews @ j[3:]  # [i, :, k] = a_i × a_k
    lin = np.where(upper, c_lin, c_lin.transpose(2, 1, 0))  # i > k: a_k × J_v,i
    ang = np.where(strict, c_ang, 0.0)
    return np.concatenate((lin, ang), axis=1)


@functools.lru_cache(maxsize=4)
def _masks(n: int) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Constant masks [i, :, k] for i <= k and i < k (np.triu costs ~9 µs per call)."""
    upper = np.triu(np.ones((n, n), dtype=bool))[:, None, :]
    strict = np.triu(np.ones((n, n), dtype=bool), 1)[:, None, :]
    upper.flags.writeable = False
    strict.flags.writeable = False
    return upper, strict


def jacobian_derivative(j: Matrix, qd: Vector) -> Matrix:
    """J̇ = Σ_i q̇_i ∂J/∂q_i (B.24) in O(n), for an all-revolute Jacobian (6, n): (6, n)."""
    jv, ax = j[:3].T, j[3:].T
    weighted = ax * qd[:, None]
    w_incl = np.cumsum(weighted, axis=0)  # Σ_{i<=j} q̇_i a_i
    w_excl = w_incl - weighted  # Σ_{i<j} q̇_i a_i
    vq = jv * qd[:, None]
    s_after = vq.sum(axis=0) - np.cumsum(vq, axis=0)  # Σ_{i>j} q̇_i J_v,i
    out = np.empty_like(j)
    out[:3] = (_cross_rows(w_incl, jv) + _cross_rows(ax, s_after)).T
    out[3:] = _cross_rows(w_excl, ax).T
    return out


def joint_accelerations(j: Matrix, j_dot: Matrix, qd: Vector, xdd: Vector) -> Vector:
    """q̈ = J⁺ (ẍ - J̇ q̇): minimum-norm joint accelerations for a task acceleration ẍ (6,)."""
    try:
        return np.asarray(j.T @ fastmath.solve(j @ j.T, xdd - j_dot @ qd))
    except ControlError as exc:
        raise ControlError("Jacobian is singular: cannot map task acceleration to joints") from exc
