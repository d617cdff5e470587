"""One arm of the cell, as the law sees it: the constant part, built once, and its kinematics.

:class:`CellArm` holds which side the arm is on, its block of the grasp's W⁺, the object, and a
pinocchio model of the arm on its rail rooted in the station frame: a prismatic joint along x_B
placed at ^S_B T(d = 0) of (3.3)/(3.4), then the 7 joints of ``wam`` — so pinocchio's world is
{S}, the tool Jacobian comes out in station axes with the rail column (2.31) first, and an
operational frame on link 7 at ^T_O T is the object as this chain sees it (2.19).

The model's ``data`` and the q/q̇ buffers are scratch space owned by the instance: results are
fresh arrays, but one CellArm must not be used from two threads at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from controller.grasp import Grasp
from controller.model import TOOL_FRAME, WamModel, wam7
from controller.object_model import ObjectParams
from controller.object_pose import ObjectEstimate
from controller.rail import Side, station_base_home
from wamcell import wam_data

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

OBJECT_FRAME = "object"


def station_model(wam: WamModel, side: Side, tool_object: pin.SE3,
                  home_offset: float = wam_data.RAIL_HOME_OFFSET) -> pin.Model:
    """The 8-DOF ``[d, q1..q7]`` model in the station frame, with frames "tool" and "object"."""
    rail = pin.Model()
    jid = rail.addJoint(0, pin.JointModelPX(), station_base_home(side, home_offset), "rail",
                        np.array([1e4]), np.array([1e6]), np.array([-1e3]), np.array([1e3]))
    rail.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
    sled = rail.addFrame(pin.Frame("sled", jid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model = pin.appendModel(rail, wam.pin_model, sled, pin.SE3.Identity())
    tool = model.frames[model.getFrameId(TOOL_FRAME)]
    model.addFrame(pin.Frame(OBJECT_FRAME, tool.parentJoint, 0, tool.placement * tool_object,
                             pin.FrameType.OP_FRAME))
    return model


@dataclass(frozen=True, eq=False)
class CellArm:
    """The constant part of one arm in the cell (see the module docstring).

    side: left/right ((3.3)/(3.4)); index: this arm's block in the grasp (0 left, 1 right);
    grasp: the rigid grasp of the object; obj: the object's rigid-body data; wam: the arm's
    7-DOF model (its own base frame); home_offset: station x of the rail homes, m.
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
    pin_model: pin.Model = field(init=False, repr=False)
    pin_data: pin.Data = field(init=False, repr=False)
    tool_id: int = field(init=False, repr=False)
    object_id: int = field(init=False, repr=False)
    q8: Vector = field(init=False, repr=False)
    qd8: Vector = field(init=False, repr=False)
    _x_sign: float = field(init=False, repr=False)
    _home_x: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "w_block", self.grasp.arm_block(self.index))
        home = station_base_home(self.side, self.home_offset)
        object.__setattr__(self, "station_home", home)
        object.__setattr__(self, "r_sb", np.array(home.rotation))
        object.__setattr__(self, "_x_sign", float(home.rotation[0, 0]))
        object.__setattr__(self, "_home_x", float(home.translation[0]))
        tool_object = pin.SE3(self.grasp.tool_object[self.index])
        object.__setattr__(self, "tool_object", tool_object)
        model = station_model(self.wam, self.side, tool_object, self.home_offset)
        object.__setattr__(self, "pin_model", model)
        object.__setattr__(self, "pin_data", model.createData())
        object.__setattr__(self, "tool_id", model.getFrameId(TOOL_FRAME))
        object.__setattr__(self, "object_id", model.getFrameId(OBJECT_FRAME))
        object.__setattr__(self, "q8", np.zeros(8))
        object.__setattr__(self, "qd8", np.zeros(8))

    @property
    def x_sign(self) -> float:
        """+1 if the base x axis is the station's (left), -1 if opposite (right)."""
        return self._x_sign

    def station_base(self, d: float) -> pin.SE3:
        """^S_B T for a sled at d (3.3)/(3.4)."""
        t = pin.SE3(self.station_home)
        t.translation += self.r_sb[:, 0] * d
        return t

    def tool_x_in_base(self, p_station_tool: Vector, d: float) -> float:
        """The tool's x in this arm's base frame from its station position (Φ1 of (2.45)), m."""
        return self._x_sign * (float(p_station_tool[0]) - self._home_x) - d


@dataclass(frozen=True, eq=False)
class Kinematics:
    """One chain's kinematics at one instant, station axes.

    j: tool Jacobian (6, 8), columns [d, q1..q7]; p_st: tool origin, m; own: the object as this
    chain sees it.
    """

    j: Matrix
    p_st: Vector
    own: ObjectEstimate


def kinematics(arm: CellArm, q: Vector, qd: Vector, rail: float, rail_vel: float) -> Kinematics:
    """FK (3.1), the tool Jacobian with the rail column (2.31), and (2.19) with the object twist."""
    model, data, q8, qd8 = arm.pin_model, arm.pin_data, arm.q8, arm.qd8
    q8[0] = rail
    q8[1:] = q
    qd8[0] = rail_vel
    qd8[1:] = qd
    pin.computeJointJacobians(model, data, q8)
    p_st = pin.updateFramePlacement(model, data, arm.tool_id).translation.copy()
    t_so = pin.updateFramePlacement(model, data, arm.object_id).homogeneous
    j = pin.getFrameJacobian(model, data, arm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    twist = pin.getFrameJacobian(model, data, arm.object_id, pin.LOCAL_WORLD_ALIGNED) @ qd8
    return Kinematics(j, p_st, ObjectEstimate(t_so, twist))
