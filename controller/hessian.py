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

import numpy as np
import numpy.typing as npt

from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _cross_rows(a: Matrix, b: Matrix) -> Matrix:
    """Cross product over the last axis (cheaper than np.cross for small arrays)."""
    return np.asarray(a[..., _I1] * b[..., _I2] - a[..., _I2] * b[..., _I1])


def kinematic_hessian(j: Matrix) -> Matrix:
    """H[i, :, k] = ∂J[:, k]/∂q_i for an all-revolute geometric Jacobian (6, n): (n, 6, n)."""
    n = j.shape[1]
    jv, ax = j[:3].T, j[3:].T
    c_lin = _cross_rows(ax[:, None, :], jv[None, :, :])  # [i, k] = a_i × J_v,k
    c_ang = _cross_rows(ax[:, None, :], ax[None, :, :])  # [i, k] = a_i × a_k
    upper = np.triu(np.ones((n, n), dtype=bool))  # i <= k
    lin = np.where(upper[:, :, None], c_lin, c_lin.transpose(1, 0, 2))
    ang = np.where(np.triu(upper, 1)[:, :, None], c_ang, 0.0)
    return np.concatenate([lin, ang], axis=2).transpose(0, 2, 1)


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
    jjt = j @ j.T
    rhs = xdd - j_dot @ qd
    try:
        return np.asarray(j.T @ np.linalg.solve(jjt, rhs))
    except np.linalg.LinAlgError as exc:
        raise ControlError("Jacobian is singular: cannot map task acceleration to joints") from exc
