"""Joint friction: the Coulomb + viscous model (5.1) and its identification from
constant-velocity runs, as the thesis's chapter 5 proposes (it had no friction compensation).

Model per joint: ``τ_f = f_C sign(q̇) + f_V q̇`` (N·m; f_C in N·m, f_V in N·m·s/rad). For
compensation the sign is smoothed to ``tanh(q̇ / v_smooth)``: the Kalman velocity still carries
noise near rest, and a hard sign would turn it into chattering (the thesis warns of
"oscillatory Coulomb effects").

Identification: drive each joint at several constant velocities; at constant velocity the
measured torque minus the rigid-body model (gravity and Coriolis, no friction) is friction.
Least squares on the regressor ``[sign(q̇), q̇]`` over the samples that move fast enough gives
(f_C, f_V) per joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controller.model import WamModel
from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FrictionModel:
    """coulomb (n,) N·m, viscous (n,) N·m·s/rad, v_smooth: rad/s width of the smoothed sign
    (0 for the exact sign of (5.1))."""

    coulomb: Vector
    viscous: Vector
    v_smooth: float = 0.02

    def __post_init__(self) -> None:
        fc = np.array(self.coulomb, dtype=np.float64)
        fv = np.array(self.viscous, dtype=np.float64)
        if fc.shape != fv.shape or fc.ndim != 1 or self.v_smooth < 0:
            raise ConfigError("friction needs equal-length coulomb/viscous and v_smooth >= 0",
                              key="friction", value=(self.coulomb, self.viscous, self.v_smooth))
        fc.flags.writeable = False
        fv.flags.writeable = False
        object.__setattr__(self, "coulomb", fc)
        object.__setattr__(self, "viscous", fv)

    def torque(self, qd: Vector) -> Vector:
        """Friction torque the joints feel at velocity q̇ (to be added to the command), (n,)."""
        sign = np.tanh(qd / self.v_smooth) if self.v_smooth > 0 else np.sign(qd)
        return np.asarray(self.coulomb * sign + self.viscous * qd)


def identify_friction(qd: npt.ArrayLike, tau_measured: npt.ArrayLike, tau_model: npt.ArrayLike, *,
                      min_speed: float = 0.05, v_smooth: float = 0.02,
                      mask: npt.ArrayLike | None = None) -> FrictionModel:
    """Fit (5.1) per joint from constant-velocity samples.

    qd, tau_measured, tau_model: (N, n) arrays — joint velocities (rad/s), the torques the
    joints applied (N·m) and the model's torques for the same (q, q̇, q̈ = 0). Samples with
    |q̇| < min_speed are ignored, and so are those where ``mask`` (N, n), e.g. from
    :func:`constant_velocity_mask`, is False. Needs motion in both directions on every joint.
    """
    v = np.asarray(qd, dtype=np.float64)
    meas = np.asarray(tau_measured, dtype=np.float64)
    mod = np.asarray(tau_model, dtype=np.float64)
    if v.ndim != 2 or not v.shape == meas.shape == mod.shape:
        raise ConfigError("identification data must be (samples, joints) arrays of one shape",
                          key="friction.data", value=(v.shape, meas.shape, mod.shape))
    resid = meas - mod
    keep = np.ones(v.shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if keep.shape != v.shape:
        raise ConfigError("identification mask must have the data's shape", key="friction.mask",
                          value=keep.shape, expected=str(v.shape))
    n = v.shape[1]
    fc, fv = np.zeros(n), np.zeros(n)
    for j in range(n):
        use = keep[:, j] & (np.abs(v[:, j]) >= min_speed)
        vj = v[use, j]
        if np.count_nonzero(vj > 0) < 2 or np.count_nonzero(vj < 0) < 2:
            raise ConfigError(f"joint {j + 1} needs samples moving both ways above {min_speed}",
                              key="friction.data", value=int(use.sum()),
                              expected="at least 2 samples per direction")
        regressor = np.column_stack([np.sign(vj), vj])
        (fc[j], fv[j]), *_ = np.linalg.lstsq(regressor, resid[use, j], rcond=None)
    return FrictionModel(fc, fv, v_smooth)


def constant_velocity_mask(qdd: npt.ArrayLike, max_accel: float = 0.05) -> npt.NDArray[np.bool_]:
    """Which samples are at (near) constant velocity, per joint: |q̈| <= max_accel, (N, n)."""
    return np.asarray(np.abs(np.asarray(qdd, dtype=np.float64)) <= max_accel)


def identify_from_runs(wam: WamModel, t: npt.ArrayLike, q: npt.ArrayLike, qd: npt.ArrayLike,
                       tau: npt.ArrayLike, *, max_accel: float = 0.05, min_speed: float = 0.05,
                       v_smooth: float = 0.02) -> FrictionModel:
    """The whole chapter-5 procedure on logged runs of the arm.

    t: sample times, s (N,); q, qd: joint angles and velocities (N, 7); tau: the torques the
    joints applied (N, 7). The rigid-body model's torques ``RNE(q, q̇, 0)`` are subtracted, the
    samples where a joint is not at constant velocity (|q̈| from differencing q̇ above
    ``max_accel``) are dropped, and (5.1) is fitted per joint.
    """
    tt = np.asarray(t, dtype=np.float64)
    qa, qda = np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64)
    if tt.ndim != 1 or qa.shape != (tt.shape[0], wam.nq) or qda.shape != qa.shape \
            or tt.shape[0] < 3 or np.any(np.diff(tt) <= 0):
        raise ConfigError("runs need increasing times (N,) and q, qd of shape (N, 7)",
                          key="friction.runs", value=(tt.shape, qa.shape, qda.shape))
    model = np.array([wam.rnea(qi, qdi, np.zeros(wam.nq)) for qi, qdi in zip(qa, qda, strict=True)])
    qdd = np.gradient(qda, tt, axis=0)
    return identify_friction(qda, tau, model, min_speed=min_speed, v_smooth=v_smooth,
                             mask=constant_velocity_mask(qdd, max_accel))
