"""Redundancy resolution (2.43)-(2.50), the nullspace projector of B.3, and the joint-limit
springs of C.2.

The arm on its rail has 8 axes for a 6-D task. Two secondary variables (2.45)/(2.46) are held by
proportional springs whose torques (2.49) are projected into the Jacobian's nullspace (2.50):

* Φ1, the tool's distance ahead of its own carriage along the rail: (2.45) writes it as
  ``^S x(q) - q_1`` (station x of the tool minus the rail coordinate), which is that distance
  only for the left arm (whose base axes are the station's); for the right arm (3.4) it would
  mix in 2 d. We use what it means for both: Φ1 = ^B x_tool(q), the tool's x in the arm's
  own base frame, with Jacobian ``[0, J_B[0, :]]`` ((2.47): the rail column cancels).
* Φ2, one wrist/elbow joint angle (2.46); (2.48) selects entry 6 of ``[d, q1..q7]``, WAM joint 5,
  which is the default ``joint_index=4`` (0-based among q1..q7).

The projector ``P = I - Jᵀ (J Jᵀ)⁻¹ J`` (B.17) makes ``J P τ = 0``: the projected torques
produce no tool wrench (``(Jᵀ)⁺ P τ = 0``, B.16).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from controller.manipulability import manipulability_gradient
from wamcell import wam_data
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class NullspaceGains:
    """Secondary-task springs (2.49) and the optional manipulability objective.

    k_offset: N/m on Φ1 (tool x in the base frame); offset_des: its set point, m.
    k_joint: N·m/rad on Φ2; joint_des: its set point, rad; joint_index: which WAM joint (0-based).
    k_manip: gain of the manipulability-gradient ascent, N·m per unit of ∂w/∂q (0 = off).
    The thesis gives no gain values; the defaults are ours (soft, so friction, which the thesis
    relies on for nullspace damping, dominates).
    """

    k_offset: float = 100.0
    offset_des: float = 0.45
    k_joint: float = 2.0
    joint_des: float = 0.0
    joint_index: int = 4
    k_manip: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.joint_index < wam_data.WAM_DOF:
            raise ConfigError("nullspace joint index out of range", key="nullspace.joint_index",
                              value=self.joint_index, expected="0..6")
        if min(self.k_offset, self.k_joint, self.k_manip) < 0:
            raise ConfigError("nullspace gains must be >= 0", key="nullspace",
                              value=(self.k_offset, self.k_joint, self.k_manip), expected=">= 0")


def redundancy_torque(j_arm: Matrix, dx_dq: Vector, x_base: float, q: Vector,
                      gains: NullspaceGains) -> Vector:
    """τ_Φ of (2.49) for the 8 axes ``[d, q1..q7]``, before projection, (8,).

    j_arm: the arm's (6, 7) Jacobian in any fixed axes (for the manipulability objective);
    dx_dq: ∂Φ1/∂q, the first row of the arm's base-frame Jacobian (7,); x_base: Φ1 = the
    tool's x in the base frame, m; q: joint angles (7,).
    """
    tau = np.zeros(8)
    tau[1:] = dx_dq * (gains.k_offset * (gains.offset_des - x_base))
    tau[1 + gains.joint_index] += gains.k_joint * (gains.joint_des - q[gains.joint_index])
    if gains.k_manip > 0:
        tau[1:] += gains.k_manip * manipulability_gradient(j_arm)
    return tau


def projector(j: Matrix) -> Matrix:
    """(2.50)/(B.17): P = I - Jᵀ (J Jᵀ)⁻¹ J for a (6, n) Jacobian, (n, n)."""
    try:
        return np.asarray(np.eye(j.shape[1]) - j.T @ np.linalg.solve(j @ j.T, j))
    except np.linalg.LinAlgError as exc:
        raise ControlError("Jacobian is singular: no nullspace projector") from exc


def project(j: Matrix, tau: Vector) -> Vector:
    """P τ without forming P: ``τ - Jᵀ (J Jᵀ)⁻¹ (J τ)``, (n,)."""
    try:
        return np.asarray(tau - j.T @ np.linalg.solve(j @ j.T, j @ tau))
    except np.linalg.LinAlgError as exc:
        raise ControlError("Jacobian is singular: no nullspace projection") from exc


@dataclass(frozen=True, eq=False)
class JointLimitSprings:
    """C.2: rotational springs that engage ``margin`` inside each joint limit.

    lower/upper: limits, rad (Table C.1); margin: rad (0.03); stiffness: N·m/rad per joint.
    """

    lower: Vector
    upper: Vector
    margin: float
    stiffness: Vector
    engage_low: Vector = field(init=False, repr=False)
    engage_high: Vector = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=np.float64) + self.margin
        hi = np.array(self.upper, dtype=np.float64) - self.margin
        if lo.shape != hi.shape or np.any(lo > hi):
            raise ConfigError("joint-limit springs overlap: margin too large for the range",
                              key="joint_limits", value=(self.lower, self.upper, self.margin))
        object.__setattr__(self, "engage_low", lo)
        object.__setattr__(self, "engage_high", hi)

    @classmethod
    def wam(cls, stiffness: npt.ArrayLike | None = None,
            margin: float = wam_data.JOINT_LIMIT_SPRING_MARGIN) -> JointLimitSprings:
        """Table C.1 limits with the C.2 margin and our default stiffness."""
        k = wam_data.JOINT_LIMIT_SPRING_STIFFNESS if stiffness is None else stiffness
        kv = np.array(k, dtype=np.float64)
        if kv.shape != (wam_data.WAM_DOF,) or np.any(kv < 0) or margin < 0:
            raise ConfigError("joint-limit springs need 7 stiffnesses >= 0 and a margin >= 0",
                              key="joint_limits", value=(k, margin), expected="7 × N·m/rad")
        lo = np.array([lim.lower for lim in wam_data.JOINT_LIMITS])
        hi = np.array([lim.upper for lim in wam_data.JOINT_LIMITS])
        return cls(lo, hi, margin, kv)

    def torque(self, q: Vector) -> Vector:
        """Spring torques, N·m, (7,): positive below ``lower + margin``, negative above
        ``upper - margin``, zero in between."""
        inside = np.minimum(np.maximum(q, self.engage_low), self.engage_high)
        return np.asarray(self.stiffness * (inside - q))
