"""The per-arm cooperative impedance law (2.18) with time-varying stiffness: one pure call per
arm and control cycle.

``compute(state, target, gains, arm, peer=None) -> ArmCommand``

* ``state`` (:class:`ArmState`): this arm's q, q̇ (Kalman estimates), rail position and speed;
* ``target`` (:class:`~controller.object_pose.ObjectTarget`): the desired object motion;
* ``gains`` (:class:`Gains`): stiffness law, damping, nullspace, limits, options;
* ``arm`` (:class:`CellArm`): everything constant, precomputed once — the model, which side,
  the grasp and W⁺, the object;
* ``peer``: the other arm's own-chain object estimate from the ring (None: own chain only).

Steps (thesis 2.3): FK and Jacobian (3.1)/(2.30), the object pose from this chain (2.19) and
optionally the consensus with the peer's, errors (2.22)-(2.26), the stiffness force (2.27) or
the constant law, the object force (2.9) in the sign convention of ``controller`` (restoring),
the split W⁺ (2.14)-(2.16) with the frame bookkeeping of 2.3.7 (station → object axes for W⁺,
object → base axes for the Jacobian), the Jacobian with the rail column (2.31), inverse dynamics
(2.33), nullspace (2.45)-(2.50), joint-limit and rail-boundary springs (C.2), optional friction
compensation (5.1), and the rail force → position (3.5).

The result depends only on the arguments. ``arm`` owns pinocchio's scratch data, so one
``CellArm`` must not be used by two threads at once (the simulator holds one per arm).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from controller import frames, object_model
from controller.friction import FrictionModel
from controller.grasp import Grasp
from controller.hessian import jacobian_derivative, joint_accelerations
from controller.model import WamModel, wam7
from controller.nullspace import JointLimitSprings, NullspaceGains, project, redundancy_torque
from controller.object_model import ObjectParams
from controller.object_pose import ObjectEstimate, ObjectTarget
from controller.rail import RailLimits, Side, rail_boundary_force, rail_setpoint, station_base_home
from controller.stiffness import StiffnessLaw
from wamcell import wam_data
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

_DOF = wam_data.WAM_DOF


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
        if np.shape(self.q) != (_DOF,) or np.shape(self.qd) != (_DOF,):
            raise ControlError(f"arm state needs q and qd of shape (7,), got "
                               f"{np.shape(self.q)} and {np.shape(self.qd)}")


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
    md: desired inertia M_d (6, 6); None means M_0 (the thesis's choice), which removes F_ext
        from the law. With another M_d the unmeasured F_ext is taken as zero.
    model_object: include M_0 Ẍ_des and B_0 (Table 4.2 ran with and without them).
    nullspace, joint_limits, rail_limits: see their classes. rail_stiffness: K_RTU of (3.5), N/m.
    friction: compensation model (5.1) added to the joint torques, or None.
    hessian_qdd: feed RNE with q̈ = J⁺(ẍ_des - J̇ q̇) (B.4, corrected) instead of q̈ = 0.
    consensus_weight: weight of the peer's estimate in the object pose when a peer is given.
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
class CellArm:
    """The constant part of one arm in the cell (built once; see the module docstring).

    side: left/right ((3.3)/(3.4)); index: this arm's block in the grasp (0 left, 1 right);
    grasp: the rigid grasp of the object; obj: the object's rigid-body data.
    """

    side: Side
    index: int
    grasp: Grasp
    obj: ObjectParams
    wam: WamModel = field(default_factory=wam7)
    home_offset: float = wam_data.RAIL_HOME_OFFSET
    w_block: Matrix = field(init=False, repr=False)
    station_home: pin.SE3 = field(init=False, repr=False)
    r_sb: Matrix = field(init=False, repr=False)
    tool_object: pin.SE3 = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "w_block", self.grasp.arm_block(self.index))
        home = station_base_home(self.side, self.home_offset)
        object.__setattr__(self, "station_home", home)
        object.__setattr__(self, "r_sb", np.array(home.rotation))
        object.__setattr__(self, "tool_object", pin.SE3(self.grasp.tool_object[self.index]))

    def station_base(self, d: float) -> pin.SE3:
        """^S_B T for a sled at d (3.3)/(3.4)."""
        return pin.SE3(self.r_sb, self.station_home.translation + self.r_sb[:, 0] * d)



@dataclass(frozen=True, eq=False)
class LawDiagnostics:
    """What one step computed, for telemetry and tests (station axes unless noted).

    estimate: this arm's own-chain object estimate (publish it to the peer).
    used: the estimate the law acted on (own, or the consensus).
    error, error_rate: E and Ė (2.22)-(2.26). stiffness: K(t) = F/E per axis (2.27)/(2.28).
    stiffness_force: F_K(E). object_wrench: F_robot (2.9). arm_wrench: this arm's [f; μ] at its
    tool, base axes. tau_task, tau_null, tau_limits: the (8,) parts [rail, q1..q7] of the command.
    """

    estimate: ObjectEstimate
    used: ObjectEstimate
    error: Vector
    error_rate: Vector
    stiffness: Vector
    stiffness_force: Vector
    object_wrench: Vector
    arm_wrench: Vector
    tau_task: Vector
    tau_null: Vector
    tau_limits: Vector


@dataclass(frozen=True, eq=False)
class ArmCommand:
    """tau: joint torques, N·m (7,); rail_force: N along +d; rail_setpoint: (3.5) position
    command for the Galil, m; diagnostics: see :class:`LawDiagnostics`."""

    tau: Vector
    rail_force: float
    rail_setpoint: float
    diagnostics: LawDiagnostics


def _kinematics(state: ArmState, arm: CellArm) -> tuple[Matrix, pin.SE3]:
    """FK + Jacobian of the tool in base axes: (J (6, 7), ^B_T T)."""
    model, data = arm.wam.pin_model, arm.wam.pin_data
    pin.computeJointJacobians(model, data, state.q)
    pin.updateFramePlacement(model, data, arm.wam.tool_frame_id)
    j = pin.getFrameJacobian(model, data, arm.wam.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
    return j, data.oMf[arm.wam.tool_frame_id]


def _own_estimate(state: ArmState, arm: CellArm, j: Matrix, t_bt: pin.SE3
                  ) -> tuple[ObjectEstimate, Vector]:
    """(2.19) and the object twist from this chain; also returns the tool position p_ST."""
    t_st = arm.station_base(state.rail) * t_bt
    t_so = t_st * arm.tool_object
    v_b = j @ state.qd
    v_b[0] += state.rail_vel  # (2.31): the rail moves the tool along x_B
    twist = (v_b.reshape(2, 3) @ arm.r_sb.T).reshape(6)  # both halves into station axes
    # rigid grasp: v_O = v_T + ω × (p_O - p_T), with p_O - p_T = R_ST ^T p_O
    twist[:3] += frames.cross(twist[3:], t_st.rotation @ arm.tool_object.translation)
    return ObjectEstimate(t_so.homogeneous, twist), t_st.translation


def estimate_object(state: ArmState, arm: CellArm) -> ObjectEstimate:
    """This arm's own-chain estimate of the object (what it shares with its peer)."""
    j, t_bt = _kinematics(state, arm)
    return _own_estimate(state, arm, j, t_bt)[0]


def _blend(own: ObjectEstimate, peer: ObjectEstimate, w: float) -> ObjectEstimate:
    """Two-estimate consensus: geodesic interpolation of the rotation, linear otherwise."""
    r_own = own.pose[:3, :3]
    r = r_own @ pin.exp3(w * pin.log3(r_own.T @ peer.pose[:3, :3]))
    p = own.pose[:3, 3] + w * (peer.pose[:3, 3] - own.pose[:3, 3])
    return ObjectEstimate(frames.transform(r, p), own.twist + w * (peer.twist - own.twist))


def _object_wrench(target: ObjectTarget, used: ObjectEstimate, gains: Gains, obj: ObjectParams,
                   impedance: Vector) -> Vector:
    """F_robot of (2.9) in the restoring convention, station axes."""
    if not gains.model_object:
        return impedance
    r_so = used.pose[:3, :3]
    inertia_s = r_so @ obj.inertia @ r_so.T
    acc = target.accel if gains.md_inv is None else target.accel + gains.md_inv @ impedance
    wrench = np.concatenate([obj.mass * acc[:3], inertia_s @ acc[3:]])
    if gains.md_inv is None:
        wrench += impedance
    return np.asarray(wrench + object_model.body_forces(obj, inertia_s, used.twist[3:]))


def _tool_acceleration(target: ObjectTarget, used: ObjectEstimate, p_st: Vector) -> Vector:
    """Desired tool acceleration [a; α] (station axes) for a rigid grasp of the object."""
    r = p_st - used.pose[:3, 3]
    w = used.twist[3:]
    a = target.accel[:3] + frames.cross(target.accel[3:], r) + frames.cross(w, frames.cross(w, r))
    return np.concatenate([a, target.accel[3:]])


def compute(state: ArmState, target: ObjectTarget, gains: Gains, arm: CellArm,
            peer: ObjectEstimate | None = None) -> ArmCommand:
    """One control step of (2.18) for one arm; see the module docstring."""
    j, t_bt = _kinematics(state, arm)
    own, p_st = _own_estimate(state, arm, j, t_bt)
    used = own if peer is None else _blend(own, peer, gains.consensus_weight)

    t_des = target.pose
    error = np.concatenate([t_des[:3, 3] - used.pose[:3, 3],
                            frames.rotation_error(t_des[:3, :3], used.pose[:3, :3])])
    error_rate = target.twist - used.twist
    f_k = gains.stiffness.force(error)
    wrench_s = _object_wrench(target, used, gains, arm.obj, gains.kv * error_rate + f_k)

    # 2.3.7: station -> object axes for W⁺ (p_i are object-frame), object -> base for J
    # (rows @ R) rotates both 3-vector halves by Rᵀ at once
    r_so = used.pose[:3, :3]
    wrench_o = (wrench_s.reshape(2, 3) @ r_so).reshape(6)
    mine_o = arm.w_block @ wrench_o
    mine_b = (mine_o.reshape(2, 3) @ (r_so.T @ arm.r_sb)).reshape(6)  # R_BO = R_SBᵀ R_SO

    j8 = np.empty((6, 8))
    j8[:, 0] = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (2.31)
    j8[:, 1:] = j
    tau_task = j8.T @ mine_b

    qd = state.qd
    if gains.hessian_qdd:
        acc_s = _tool_acceleration(target, used, p_st)
        xdd_b = np.concatenate([arm.r_sb.T @ acc_s[:3], arm.r_sb.T @ acc_s[3:]])
        qdd = joint_accelerations(j, jacobian_derivative(j, qd), qd, xdd_b)
    else:
        qdd = np.zeros(_DOF)
    model, data = arm.wam.pin_model, arm.wam.pin_data
    tau_rne = pin.rnea(model, data, state.q, qd, qdd)

    tau_phi = redundancy_torque(j, t_bt.translation, state.q, gains.nullspace)
    tau_null = project(j8, tau_phi)
    tau_limits = np.empty(8)
    tau_limits[0] = rail_boundary_force(state.rail, gains.rail_limits)
    tau_limits[1:] = gains.joint_limits.torque(state.q)

    total = tau_task + tau_null + tau_limits
    tau = tau_rne + total[1:]
    if gains.friction is not None:
        tau += gains.friction.torque(qd)
    if not np.all(np.isfinite(tau)) or not np.isfinite(total[0]):
        raise ControlError("control law produced non-finite torques")
    rail_force = float(total[0])
    d_ref = state.rail if state.rail_ref is None else state.rail_ref
    diag = LawDiagnostics(own, used, error, error_rate, gains.stiffness.secant(error, f_k), f_k,
                          wrench_s, mine_b, tau_task, tau_null, tau_limits)
    return ArmCommand(tau, rail_force, rail_setpoint(d_ref, rail_force, gains.rail_stiffness), diag)
