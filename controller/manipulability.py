"""Jacobian condition and manipulability (4.15), and the manipulability gradient used as an
optional nullspace objective (the thesis's chapter 5 proposes it).

(4.15) C_J = sqrt(J Jᵀ): its eigenvalues are the singular values σ of J. Returned per axis is
the diagonal of C_J — the motion the arm can make along each task axis per unit joint speed
(Figure 4.21 plots such per-axis values); ``condition`` is σ_max/σ_min and ``manipulability``
Yoshikawa's w = sqrt(det(J Jᵀ)) = Π σ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controller import fastmath
from controller.hessian import kinematic_hessian

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Conditioning:
    """singular_values (6,) descending; axis (6,) the diagonal of sqrt(J Jᵀ); condition (σmax /
    σmin, inf when singular); manipulability w = Π σ."""

    singular_values: Vector
    axis: Vector
    condition: float
    manipulability: float


def conditioning(j: Matrix) -> Conditioning:
    """(4.15) for a (6, n) Jacobian (mixed units: m and rad per rad)."""
    lam, vecs = fastmath.eigh(j @ j.T)  # numpy.linalg.eigh's numbers, less overhead
    lam = np.clip(lam, 0.0, None)
    sigma = np.sqrt(lam)[::-1]
    c_j = (vecs * np.sqrt(lam)) @ vecs.T
    cond = float(sigma[0] / sigma[-1]) if sigma[-1] > 0 else float("inf")
    return Conditioning(sigma, np.diag(c_j).copy(), cond, float(np.prod(sigma)))


def axis_conditioning(j: Matrix) -> Vector:
    """``conditioning(j).axis`` alone -- the diagonal of sqrt(J Jᵀ) of (4.15), (6,) -- by the
    same operations (``np.clip(x, 0, None)`` is ``np.maximum(x, 0)``), without the singular
    values, condition, product and record the telemetry does not use (once per cycle)."""
    lam, vecs = fastmath.eigh(j @ j.T)
    out: Vector = ((vecs * np.sqrt(np.maximum(lam, 0.0))) @ vecs.T).diagonal().copy()
    return out


def manipulability(j: Matrix) -> float:
    """w = sqrt(det(J Jᵀ))."""
    return float(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)))


def manipulability_gradient(j: Matrix) -> Vector:
    """∂w/∂q for an all-revolute Jacobian (6, n): ``w tr(J⁺ ∂J/∂q_k)`` per joint, (n,)."""
    jjt = j @ j.T
    w = float(np.sqrt(max(np.linalg.det(jjt), 0.0)))
    b = fastmath.solve(jjt, j)  # (J Jᵀ)⁻¹ J = (J⁺)ᵀ
    n = j.shape[1]
    return np.asarray(w * (kinematic_hessian(j).reshape(n, 6 * n) @ b.reshape(6 * n)))
