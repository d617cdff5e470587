"""Joint and rail friction (thesis (5.1)) and hard stops, as pure vectorised functions.

The model is (5.1), F_f = f_C·sign(q̇) + f_V·q̇, with sign regularised to tanh(q̇/v_s). The
plant integrates it *implicitly*: instead of a force it gets a velocity-dependent damping
coefficient b(q̇) (the secant F_f(q̇)/q̇, always >= 0 and bounded by f_C/v_s + f_V), and the
integrator solves (M + h·B)·a = τ - h(q, q̇) - B·q̇ (see ``emulators.plant.plant``), i.e. the
friction force is -B·q̇ at the *end* of the step. A damper integrated implicitly can never
reverse a velocity, so Coulomb friction does not chatter and stays stable for any step h, even
with the tiny wrist inertias. The price is creep: under a load L < f_C a joint moves at
v_s·atanh(L/f_C) instead of sticking (for v_s = 1e-3 rad/s and L = f_C/2: 0.55 mrad/s).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Vector = npt.NDArray[np.float64]


def friction_force(qd: Vector, coulomb: Vector, viscous: Vector, v_s: Vector) -> Vector:
    """(5.1) with regularised sign: f_C·tanh(q̇/v_s) + f_V·q̇ (opposes motion when negated)."""
    out: Vector = coulomb * np.tanh(qd / v_s) + viscous * qd
    return out


def friction_damping(qd: Vector, coulomb: Vector, viscous: Vector, v_s: Vector) -> Vector:
    """The secant damping b(q̇) = F_f(q̇)/q̇ of :func:`friction_force`, >= 0.

    At q̇ = 0 it is the limit f_C/v_s + f_V. Units: N·m·s/rad (joints) or N·s/m (rail).
    """
    # tanh(x)/x -> 1 as x -> 0; tanh of a subnormal-free tiny x is x itself, so no branch
    x = np.maximum(np.abs(qd) / v_s, 1e-300)
    out: Vector = coulomb / v_s * (np.tanh(x) / x) + viscous
    return out


def stop_force(q: Vector, lower: Vector, upper: Vector, stiffness: Vector) -> Vector:
    """Spring force of the hard stops, only beyond a limit: k·(lower - q) or k·(upper - q)."""
    out: Vector = stiffness * (np.maximum(lower - q, 0.0) - np.maximum(q - upper, 0.0))
    return out


def stop_damping(q: Vector, lower: Vector, upper: Vector, damping: Vector) -> Vector:
    """Damping coefficient of the hard stops: ``damping`` beyond a limit, 0 inside."""
    out: Vector = np.where((q < lower) | (q > upper), damping, 0.0)
    return out
