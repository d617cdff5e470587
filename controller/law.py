"""The per-arm cooperative impedance law (2.18) with time-varying stiffness: one pure call per
arm and control cycle.

``compute(state, target, gains, arm, peer=None) -> ArmCommand``

* ``state`` (:class:`ArmState`): this arm's q, q̇ (Kalman estimates), rail position and speed;
* ``target`` (:class:`~controller.object_pose.ObjectTarget`): the desired object motion;
* ``gains`` (:class:`Gains`): stiffness law, damping, nullspace, limits, options;
* ``arm`` (:class:`CellArm`): everything constant, precomputed once — the model, which side,
  the grasp and W⁺, the object;
* ``peer``: the other arm's own-chain object estimate from the ring (None: own chain only).

Steps (thesis 2.3): FK and Jacobian (3.1)/(2.30) with the rail column (2.31), the object pose
from this chain (2.19) and optionally the consensus with the peer's, errors (2.22)-(2.26), the
stiffness force (2.27) or the constant law, the object force (2.9) in the sign convention of
``controller`` (restoring), the split W⁺ (2.14)-(2.16) with the frame bookkeeping of 2.3.7
(station → object axes for W⁺, whose grasp vectors are object-frame; object → station axes for
the Jacobian, which ``CellArm``'s station-rooted model gives in station axes — equivalent to the
thesis's base- or tool-frame Jacobian with the wrench rotated to match), inverse dynamics
(2.33), nullspace (2.45)-(2.50), joint-limit and rail-boundary springs (C.2), optional friction
compensation (5.1), and the rail force → position (3.5).

The result depends only on the arguments. ``arm`` owns pinocchio's scratch data, so one
``CellArm`` must not be used by two threads at once (the simulator holds one per arm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from controller import fastmath, frames
from controller.cell import CellArm, Kinematics, kinematics
from controller.friction import FrictionModel
from controller.hessian import joint_accelerations
from controller.nullspace import JointLimitSprings, NullspaceGains, redundancy_torque
from controller.object_model import ObjectParams
from controller.object_pose import ObjectEstimate, ObjectTarget
from controller.rail import RailLimits, rail_boundary_force, rail_setpoint
from controller.stiffness import StiffnessLaw
from wamcell import wam_data
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

_DOF = wam_data.WAM_DOF
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False

__all__ = ["ArmCommand", "ArmState", "CellArm", "Gains", "LawDiagnostics", "compute",
           "estimate_object"]


@dataclass(frozen=True, eq=False)
class ArmState:
    """One arm's measured state. q: rad (7,); qd: rad/s (7,); rail: sled position d from its
    home, m; rail_vel: m/s; rail_ref: centre of the rail's apparent spring (3.5), m (None: the
    measured position, so the sled follows the force like an admittance)."""

    q: Vector
    qd: Vector
    rail: float = 0.0
    rail_vel: float = 0.0
    rail_ref: float | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        qd = np.asarray(self.qd, dtype=np.float64)
        if q.shape != (_DOF,) or qd.shape != (_DOF,):
            raise ControlError(f"arm state needs q and qd of shape (7,), got {q.shape} and {qd.shape}")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qd", qd)


def _vec6(name: str, v: npt.ArrayLike) -> Vector:
    a = np.array(v, dtype=np.float64)
    if a.shape != (6,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ConfigError(f"{name} must be 6 numbers >= 0", key=name, value=v,
                          expected="[x, y, z, rx, ry, rz] >= 0")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Gains:
    """Everything tunable of the law.

    stiffness: :class:`~controller.stiffness.TimeVaryingStiffness` or ``ConstantStiffness``.
    kv: damping K_v per axis, N·s/m and N·m·s/rad (6,).
    md: desired inertia M_d (6, 6), station axes; None means M_0 (the thesis's choice), which
        removes F_ext from the law. With another M_d the unmeasured F_ext is taken as zero.
    model_object: include M_0 Ẍ_des and B_0 (Table 4.2 ran with and without them).
    nullspace, joint_limits, rail_limits: see their classes. rail_stiffness: K_RTU of (3.5), N/m.
    friction: compensation model (5.1) added to the joint torques, or None.
    hessian_qdd: feed RNE with q̈ = J⁺(ẍ_des - J̇ q̇) (B.4, corrected) instead of q̈ = 0, where
        ẍ_des is the tool acceleration the desired object acceleration implies and J the arm's
        own 6×7 Jacobian (the rail is a position device; its motion is not fed forward).
    consensus_weight: weight of the peer's estimate in the object pose when a peer is given.
    rail_active: False when the rail cannot move (RTU off, fixed-base arm): the nullspace is then
        rail force is zero. The arm's nullspace is always that of its own 6×7 Jacobian (the rail
        is a position device and realises no commanded force; see ``_redundancy``).
    """

    stiffness: StiffnessLaw
    kv: Vector
    md: Matrix | None = None
    model_object: bool = True
    nullspace: NullspaceGains = field(default_factory=NullspaceGains)
    joint_limits: JointLimitSprings = field(default_factory=JointLimitSprings.wam)
    rail_limits: RailLimits = field(default_factory=RailLimits)
    rail_stiffness: float = wam_data.RAIL_APPARENT_STIFFNESS
    friction: FrictionModel | None = None
    hessian_qdd: bool = False
    consensus_weight: float = 0.5
    rail_active: bool = True
    md_inv: Matrix | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kv", _vec6("kv", self.kv))
        if self.md is not None:
            md = np.array(self.md, dtype=np.float64)
            if md.shape != (6, 6) or not np.all(np.linalg.eigvalsh(0.5 * (md + md.T)) > 0):
                raise ConfigError("md must be a positive-definite (6, 6) matrix", key="md",
                                  value=self.md, expected="(6, 6) SPD")
            object.__setattr__(self, "md", md)
            object.__setattr__(self, "md_inv", np.linalg.inv(md))
        if not self.rail_stiffness > 0:
            raise ConfigError("rail_stiffness must be > 0", key="rail_stiffness",
                              value=self.rail_stiffness, expected="> 0 N/m")
        if not 0.0 <= self.consensus_weight <= 1.0:
            raise ConfigError("consensus_weight must be in [0, 1]", key="consensus_weight",
                              value=self.consensus_weight, expected="0..1")
        if self.friction is not None and self.friction.coulomb.shape != (_DOF,):
            raise ConfigError("friction model must have 7 joints", key="friction",
                              value=self.friction.coulomb.shape, expected="(7,)")


@dataclass(frozen=True, eq=False)
class LawDiagnostics:
    """What one step computed, for telemetry and tests (station axes unless noted).

    estimate: this arm's own-chain object estimate (publish it to the peer).
    used: the estimate the law acted on (own, or the consensus).
    error, error_rate: E and Ė (2.22)-(2.26). stiffness_force: F_K(E) (2.27) or K_p E.
    object_wrench_o: F_robot (2.9) in object axes; arm_wrench: this arm's [f; μ] at its tool.
    tau_task, tau_null, tau_limits: the (8,) parts [rail, q1..q7] of the command.
    The properties ``stiffness`` (K(t)) and ``object_wrench`` (station axes) are derived on use.
    """

    estimate: ObjectEstimate
    used: ObjectEstimate
    error: Vector
    error_rate: Vector
    stiffness_force: Vector
    object_wrench_o: Vector
    arm_wrench: Vector
    tau_task: Vector
    tau_null: Vector
    tau_limits: Vector
    law: StiffnessLaw = field(repr=False)

    @property
    def stiffness(self) -> Vector:
        """K(t) = F/E per axis (2.27)/(2.28): Fmax/ξ at zero error."""
        return self.law.secant(self.error, self.stiffness_force)

    @property
    def object_wrench(self) -> Vector:
        """F_robot (2.9) in station axes, N and N·m."""
        return (self.object_wrench_o.reshape(2, 3) @ self.used.pose[:3, :3].T).reshape(6)


@dataclass(frozen=True, eq=False)
class ArmCommand:
    """tau: joint torques, N·m (7,); rail_force: N along +d; rail_setpoint: (3.5) position
    command for the Galil, m; diagnostics: see :class:`LawDiagnostics`."""

    tau: Vector
    rail_force: float
    rail_setpoint: float
    diagnostics: LawDiagnostics


def estimate_object(state: ArmState, arm: CellArm) -> ObjectEstimate:
    """This arm's own-chain estimate of the object (what it shares with its peer), (2.19)."""
    return kinematics(arm, state.q, state.qd, state.rail, state.rail_vel).own


def _blend(own: ObjectEstimate, peer: ObjectEstimate, w: float) -> ObjectEstimate:
    """Two-estimate consensus: geodesic interpolation of the rotation, linear otherwise."""
    pose = own.pose.copy()
    r_own = own.pose[:3, :3]
    pose[:3, :3] = r_own @ pin.exp3(w * pin.log3(r_own.T @ peer.pose[:3, :3]))
    pose[:3, 3] += w * (peer.pose[:3, 3] - own.pose[:3, 3])
    return ObjectEstimate(pose, own.twist + w * (peer.twist - own.twist))


def _object_wrench(target: ObjectTarget, used: ObjectEstimate, gains: Gains, obj: ObjectParams,
                   impedance: Vector) -> Vector:
    """F_robot of (2.9) in the restoring convention, *object* axes (what W⁺ needs, 2.3.7).

    Station-frame vectors are rotated into object axes in one product (rows: linear force,
    desired angular acceleration, angular velocity, impedance moment); the rotational dynamics
    I α + ω × I ω are then evaluated with the constant object-frame inertia.
    """
    r_so = used.pose[:3, :3]
    if not gains.model_object:
        return (impedance.reshape(2, 3) @ r_so).reshape(6)
    acc = target.accel if gains.md_inv is None else target.accel + gains.md_inv @ impedance
    lin = obj.mass * acc[:3] + obj.weight  # m a - m g
    moment = _ZERO3
    if gains.md_inv is None:
        lin += impedance[:3]
        moment = impedance[3:]
    rows = np.array((lin, acc[3:], used.twist[3:], moment)) @ r_so  # each row rotated by R_SOᵀ
    i_rows = rows[1:3] @ obj.inertia  # I symmetric: rows are (I α)ᵀ, (I ω)ᵀ
    rot = i_rows[0] + frames.cross(rows[2], i_rows[1]) + rows[3]
    return np.concatenate((rows[0], rot))


def _joint_accelerations(target: ObjectTarget, used: ObjectEstimate, gains: Gains, arm: CellArm,
                         kin: Kinematics) -> Vector:
    """q̈ = [0, q̈_arm] fed to RNE: zero, or the B.4 (corrected) option for the arm.

    J̇ is pinocchio's (the same quantity as the Hessian contraction q̇ᵀ H of B.24, which
    ``controller.hessian`` computes and the tests hold equal); the rail's motion changes none
    of the arm's columns.
    """
    qdd = np.zeros(8)
    if gains.hessian_qdd:
        r = kin.p_st - used.pose[:3, 3]
        w, alpha = used.twist[3:], target.accel[3:]
        a = target.accel[:3] + frames.cross(alpha, r) + frames.cross(w, frames.cross(w, r))
        pin.computeJointJacobiansTimeVariation(arm.pin_model, arm.pin_data, arm.q8, arm.qd8)
        j_dot = pin.getFrameJacobianTimeVariation(arm.pin_model, arm.pin_data, arm.tool_id,
                                                  pin.LOCAL_WORLD_ALIGNED)[:, 1:]
        qdd[1:] = joint_accelerations(kin.j[:, 1:], j_dot, arm.qd8[1:], np.concatenate((a, alpha)))
    return qdd


def _redundancy(state: ArmState, gains: Gains, arm: CellArm, kin: Kinematics
                ) -> tuple[Vector, Vector]:
    """(tau_null, tau_limits), both (8,) [rail, q1..q7]: (2.45)-(2.50) and C.2.

    The rail is a position device (3.5): it does not realise a commanded force, it goes where
    its set point says. With the sled as an admittance (``rail_ref`` None: each set point is the
    measured position plus F/K, so it moves until its force is zero) the 8-axis projection of
    (2.50) holds. With the sled a spring about a planned position (``rail_ref`` given, the
    cooperative motion) a nullspace torque projected with the 8-axis Jacobian leaves the tool
    wrench at zero only if the rail *exerts* its share, which it does not, so the arm's part of
    it pushed on the object: with Φ1's 500 N/m spring some centimetres from its set
    point, 10-20 N along x at each hand, i.e. ~5 N·m of yaw through the 0.5 m transport grasp
    (the free-space yaw runaway). So the arm's redundancy torques are projected with the arm's
    own 6×7 Jacobian (its self-motion, which holds Φ2), and Φ1 -- which the arm alone cannot
    change without moving its tool -- is held by the rail: with the tool held by the task, moving
    the sled by δd changes Φ1 by -δd, so the rail's spring force is k_offset (Φ1 - Φ1_des) along +d.
    """
    j8 = kin.j
    x_b = arm.tool_x_in_base(kin.p_st, state.rail)
    tau_phi = redundancy_torque(j8[:, 1:], j8[0, 1:] * arm.x_sign, x_b, state.q, gains.nullspace)
    limits = np.empty(8)
    limits[1:] = gains.joint_limits.torque(state.q)
    j = j8[:, 1:]
    y = fastmath.solve(j @ j.T, j @ tau_phi[1:])  # (2.50) with the arm's J: ControlError if singular
    if gains.rail_active and state.rail_ref is None:  # the sled as an admittance: (2.50) on J8
        # (the arm's projection is not used here; its solve above still refuses a singular J)
        limits[0] = rail_boundary_force(state.rail, gains.rail_limits)
        return tau_phi - j8.T @ fastmath.solve(j8 @ j8.T, j8 @ tau_phi), limits
    null = np.zeros(8)
    null[1:] = tau_phi[1:] - j.T @ y
    if gains.rail_active:
        limits[0] = rail_boundary_force(state.rail, gains.rail_limits)
        ns = gains.nullspace
        null[0] = ns.k_offset * (x_b - ns.offset_des)
        return null, limits
    limits[0] = 0.0
    return null, limits


def compute(state: ArmState, target: ObjectTarget, gains: Gains, arm: CellArm,
            peer: ObjectEstimate | None = None) -> ArmCommand:
    """One control step of (2.18) for one arm; see the module docstring."""
    kin = kinematics(arm, state.q, state.qd, state.rail, state.rail_vel)
    used = kin.own if peer is None else _blend(kin.own, peer, gains.consensus_weight)

    pose = used.pose
    error = np.empty(6)
    error[:3] = target.pose[:3, 3] - pose[:3, 3]
    error[3:] = frames.rotation_error(target.pose[:3, :3], pose[:3, :3])
    error_rate = target.twist - used.twist
    f_k = gains.stiffness.force(error)
    wrench_o = _object_wrench(target, used, gains, arm.obj, gains.kv * error_rate + f_k)

    # 2.3.7: W⁺ acts in object axes; the station-frame Jacobian wants station axes
    mine_s = ((arm.w_block @ wrench_o).reshape(2, 3) @ pose[:3, :3].T).reshape(6)
    tau_task = kin.j.T @ mine_s  # (2.31): entry 0 is the rail's share
    if not gains.rail_active:
        tau_task[0] = 0.0
    tau_null, tau_limits = _redundancy(state, gains, arm, kin)
    total = tau_task + tau_null + tau_limits
    qdd = _joint_accelerations(target, used, gains, arm, kin)
    tau = pin.rnea(arm.pin_model, arm.pin_data, arm.q8, arm.qd8, qdd)[1:] + total[1:]
    if gains.friction is not None:
        tau += gains.friction.torque(state.qd)
    rail_force = float(total[0])
    if not math.isfinite(float(tau @ tau) + rail_force):
        raise ControlError("control law produced non-finite torques")
    d_ref = state.rail if state.rail_ref is None else state.rail_ref
    diag = LawDiagnostics(kin.own, used, error, error_rate, f_k, wrench_o, mine_s, tau_task,
                          tau_null, tau_limits, gains.stiffness)
    return ArmCommand(tau, rail_force, rail_setpoint(d_ref, rail_force, gains.rail_stiffness), diag)
