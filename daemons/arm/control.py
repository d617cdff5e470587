"""The control law of one arm: the scenario's gains on ``controller.law.compute`` (2.18).

Two views of the same arm, both built once:

* cooperative: this arm's block of W⁺ for both grasps ((2.11), or (4.10) with the scenario's
  moment masks) and the modelled object M0, B0 -- the law of the cooperative trajectory;
* alone (A.3, the grasp state): the arm alone follows the object path through its own grasp:
  the desired tool pose is the desired object pose times ^O_T T, and the impedance acts at the
  tool (W = I). The error is the same "object position" error the thesis uses, but measured at
  the hand: at the object origin, 0.605 m away, the translational gains would act on the wrist
  with that lever (the problem (4.10) addresses), which at a 2 ms period exceeds the stability
  limit of the light wrist joints while they carry no object.

The nullspace set points (2.45)/(2.46) are this arm's own values when it starts and again when
it reaches its grasp pose, so the redundancy springs hold the posture instead of pulling it
somewhere the thesis never says. ``scale`` < 1 (a graceful stop) scales stiffness and damping
together; at 0 only gravity and the modelled object are compensated.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from controller import frames
from controller.friction import FrictionModel
from controller.grasp import Grasp
from controller.law import ArmState, CellArm, compute, estimate_object
from controller.law import Gains as LawGains
from controller.manipulability import axis_conditioning
from controller.nullspace import NullspaceGains
from controller.object_model import ObjectParams
from controller.object_pose import ObjectEstimate, ObjectTarget
from controller.rail import RailLimits, Side
from controller.stiffness import ConstantStiffness, StiffnessLaw, TimeVaryingStiffness
from daemons.arm.ports import LawInput, LawOutput, Vector
from wamcell.scenario import ImpedanceGains, Scenario

SIDES = {"left": (Side.LEFT, 0), "right": (Side.RIGHT, 1)}
#: WAM joint of Φ2 (2.46): (2.48)'s 1 sits at the 6th of [d, q1..q7], i.e. q5 (0-based 4)
PHI2_JOINT = 4


def stiffness_law(g: ImpedanceGains, scale: float = 1.0) -> StiffnessLaw:
    """(2.27) from Fmax and ξ, or the constant K; ``scale`` multiplies the forces."""
    if g.law == "constant":
        assert g.k_const is not None
        return ConstantStiffness(np.array(g.k_const) * scale)
    assert g.f_max is not None and g.xi is not None
    return TimeVaryingStiffness(np.array(g.f_max) * scale, np.array(g.xi))


class ImpedanceLaw:
    """The :class:`~daemons.arm.ports.Law` of one arm of a scenario's cell."""

    def __init__(self, scenario: Scenario, side: str) -> None:
        if scenario.kind != "cell":
            raise ValueError(f"{scenario.name}: the arm law needs a cell scenario")
        self.scenario, self.side = scenario, side
        csd, index = SIDES[side]
        obj = ObjectParams(scenario.object.mass, np.array(scenario.object.inertia),
                           gravity=-scenario.gravity[2])
        poses = tuple(np.array(g.pose) for g in scenario.grasps)
        masks = tuple(g.moment_mask for g in scenario.grasps)
        self.coop = CellArm(csd, index, Grasp(poses, moment_masks=masks), obj,  # type: ignore[arg-type]
                            home_offset=scenario.rail.station_offset_m)
        self.solo = CellArm(csd, 0, Grasp((np.eye(4),)), ObjectParams(0.0, np.zeros((3, 3))),
                            wam=self.coop.wam, home_offset=scenario.rail.station_offset_m)
        self._object_tool = poses[index]
        #: ^O_T T⁻¹, the tool seen from the object: constant, so inverted once (not per cycle)
        self._tool_from_object = frames.inverse(self._object_tool)
        r = scenario.rail
        self._rail_limits = RailLimits(0.0, r.track_m, r.boundary_zone_m, r.boundary_stiffness)
        c = scenario.control  # friction compensation (5.1), chapter 5's proposal; none by default
        self._friction = FrictionModel(np.array(c.friction_coulomb), np.array(c.friction_viscous),
                                       c.friction_v_smooth) if c.friction_coulomb else None
        self._nullspace = NullspaceGains(k_offset=scenario.nullspace.k[0], k_joint=scenario.nullspace.k[1],
                                         joint_index=PHI2_JOINT)
        self._cache: tuple[ImpedanceGains, float, bool, LawGains] | None = None
        #: (3.5)'s x_des: the sled's planned position, d0 + s (x_des(t) - x0) (see _rail_ref)
        self._rail_anchor: tuple[float, float] | None = None

    @staticmethod
    def _state(q: Vector, qd: Vector) -> ArmState:
        return ArmState(q[1:], qd[1:], float(q[0]), float(qd[0]))

    def home_object_pose(self, q: Vector) -> Vector:
        return np.asarray(estimate_object(self._state(q, np.zeros(8)), self.coop).pose)

    def _tool_target(self, target: ObjectTarget) -> ObjectTarget:
        """The object target moved to this arm's tool through the rigid grasp ^O_T T."""
        pose = target.pose @ self._object_tool
        r = pose[:3, 3] - target.pose[:3, 3]
        w, alpha = target.twist[3:], target.accel[3:]
        v = target.twist[:3] + frames.cross(w, r)  # np.cross's numbers, without its overhead
        a = target.accel[:3] + frames.cross(alpha, r) + frames.cross(w, frames.cross(w, r))
        return ObjectTarget(pose, np.concatenate((v, w)), np.concatenate((a, alpha)))

    def hold_posture(self, q: Vector) -> None:
        """Take the nullspace set points from posture ``q`` (8,): Φ1 the tool's x in the base
        frame (2.45), Φ2 the fifth joint (2.46)."""
        tool = self.coop.wam.fk(q[1:])
        self._rail_anchor = None
        self._nullspace = dataclasses.replace(
            self._nullspace, offset_des=float(tool[0, 3]), joint_des=float(q[1 + PHI2_JOINT]))
        self._cache = None

    def _gains(self, g: ImpedanceGains, scale: float, coop: bool) -> LawGains:
        if self._cache is not None and self._cache[:3] == (g, scale, coop):
            return self._cache[3]
        law = LawGains(stiffness_law(g, scale), np.array(g.kv) * scale,
                       model_object=coop and self.scenario.control.model_object,
                       nullspace=self._nullspace, rail_limits=self._rail_limits,
                       rail_stiffness=self.scenario.rail.stiffness,
                       consensus_weight=self.scenario.control.consensus_weight,
                       friction=self._friction if coop else None)
        self._cache = (g, scale, coop, law)
        return law

    def _rail_ref(self, d: float, x_target: float) -> float:
        """x_des of (3.5): where the sled should be, m from its home.

        The RTU is a stiff position servo made to look like a 1 N/mm spring; (3.5) needs the
        centre of that spring. It is the planned sled position: the sled at the start of the
        phase moved along the rail as the target's station x moves (s = ±1: the left base's x
        is the station's, the right's is turned by π), which keeps the tool where it was
        ahead of its carriage (Φ1, 2.45). Centring the spring on the *measured* position
        instead (an admittance) made the sled integrate every force at 0.5 m/s per N.
        """
        if self._rail_anchor is None:  # the sled where it is when the cooperative motion starts
            self._rail_anchor = (d, x_target)
        d0, x0 = self._rail_anchor
        return d0 + self.coop.x_sign * (x_target - x0)

    def compute(self, inp: LawInput) -> LawOutput:
        arm = self.coop if inp.cooperative else self.solo
        target = inp.target if inp.cooperative else self._tool_target(inp.target)
        if inp.cooperative:  # the state with its rail reference, built once (no replace)
            q, qd = inp.q, inp.qd
            rail = float(q[0])
            state = ArmState(q[1:], qd[1:], rail, float(qd[0]),
                             self._rail_ref(rail, float(target.pose[0, 3])))
        else:
            state = self._state(inp.q, inp.qd)
        peer = None
        if inp.cooperative and self.scenario.control.consensus and inp.peer is not None:
            peer = ObjectEstimate(inp.peer[0], inp.peer[1])
        gains = self._gains(inp.gains, inp.scale, inp.cooperative)
        cmd = compute(state, target, gains, arm, peer)
        d = cmd.diagnostics
        if inp.cooperative:
            pose = d.used.pose
            tool = pose @ self._tool_from_object
        else:
            tool = d.used.pose
            pose = tool @ self._tool_from_object
        j = self.coop.wam.jacobian(inp.q[1:])
        tel = {
            "x6": np.concatenate((pose[:3, 3], frames.matrix_rpy(pose[:3, :3]))),
            "e": d.error, "ed": d.error_rate, "f_stiff": d.stiffness_force,
            "stiffness": self._tangent(gains.stiffness, d.error),
            "f_obj": d.object_wrench, "manip": axis_conditioning(j),
        }
        own = d.estimate
        if not inp.cooperative:  # the solo view estimates the tool: move it to the object
            own_pose = own.pose @ self._tool_from_object
            r = own_pose[:3, 3] - own.pose[:3, 3]
            w = own.twist[3:]
            own = ObjectEstimate(own_pose, np.concatenate((own.twist[:3] + frames.cross(w, r), w)))
        return LawOutput(cmd.tau, cmd.rail_force, cmd.rail_setpoint, tool, pose, tel,
                         (own.pose, own.twist))

    @staticmethod
    def _tangent(law: StiffnessLaw, e: Vector) -> Vector:
        """The effective stiffness dF/de at the error (2.27): K0 exp(-|e|/ξ), or K (``law``:
        the cycle's own, ``stiffness_law(gains, scale)``, built once per gain change)."""
        if isinstance(law, TimeVaryingStiffness):
            return law.tangent(e)
        return np.asarray(law.k0, dtype=np.float64)
