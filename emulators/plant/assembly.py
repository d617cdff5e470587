"""One pinocchio model for the whole cell: every arm (optionally on its rail) plus the object.

The arm models come from a builder elsewhere (``controller.model.build_wam_pin_model`` for
the WAMs, :mod:`emulators.plant.planar` for the 2-D cell); this module only joins them into
one world and adds the object body, and records where each arm's coordinates live:

    q = [arm 1 (rail?, joints) | arm 2 (rail?, joints) | object]

The object is a free-flyer (6 DOF, q = position + quaternion (x, y, z, w), v = body-frame
linear and angular velocity), or for a planar cell a planar joint (x, y, θ). Its inertia is
the *real* object's (:class:`~emulators.plant.config.ObjectConfig`), not the controller's
estimate.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from emulators.plant.config import ObjectConfig
from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]

OBJECT_JOINT = "object"


@dataclass(frozen=True)
class ArmSpec:
    """One arm model to join: its name, pinocchio model, tool frame name, rail joint name.

    ``rail`` is the name of the prismatic joint in ``model`` ("" if the arm has no rail);
    every other joint of ``model`` is an arm joint, in chain order.
    """

    name: str
    model: pin.Model
    tool_frame: str
    rail: str = ""


@dataclass(frozen=True, eq=False)
class ArmLayout:
    """Where one arm lives in the cell model (indices into q and v, pinocchio ids)."""

    name: str
    dof: int
    q_start: int
    v_start: int
    rail_q: int
    rail_v: int
    tool_joint: int
    tool_frame: int
    tool_placement: pin.SE3
    lower: Vector
    upper: Vector

    @property
    def has_rail(self) -> bool:
        return self.rail_q >= 0

    @property
    def q_slice(self) -> slice:
        return slice(self.q_start, self.q_start + self.dof)

    @property
    def v_slice(self) -> slice:
        return slice(self.v_start, self.v_start + self.dof)


@dataclass(frozen=True, eq=False)
class CellModel:
    """The joined model (a template: the plant works on its own copy) and its layout."""

    model: pin.Model
    arms: tuple[ArmLayout, ...]
    object_joint: int
    object_q: int
    object_v: int
    planar: bool

    def arm(self, name: str) -> ArmLayout:
        for a in self.arms:
            if a.name == name:
                return a
        raise ConfigError(f"no arm named {name!r} (have {[a.name for a in self.arms]})",
                          key="arm", value=name, expected=" or ".join(a.name for a in self.arms))


def object_inertia(obj: ObjectConfig) -> pin.Inertia:
    """The real object's spatial inertia about the object frame origin (Table 4.1, (4.11))."""
    return pin.Inertia(obj.mass, np.array(obj.com, dtype=np.float64),
                       np.diag(np.array(obj.inertia, dtype=np.float64)))


def assemble(arms: Sequence[ArmSpec], obj: ObjectConfig, gravity: float,
             planar: bool = False) -> CellModel:
    """Join ``arms`` (their worlds coincide with the cell's world {S}) and add the object.

    Raises ConfigError if a tool frame or rail joint is missing or names collide.
    """
    if not arms:
        raise ConfigError("a cell needs at least one arm", key="arms", value=[],
                          expected="one or more arm models")
    model = arms[0].model.copy()
    for spec in arms[1:]:
        clash = set(model.names[1:]) & set(spec.model.names[1:])
        if clash:
            raise ConfigError(f"joint names clash between arms: {sorted(clash)}", key="arms",
                              value=sorted(clash), expected="a distinct prefix per arm")
        model = pin.appendModel(model, spec.model, 0, pin.SE3.Identity())
    joint = pin.JointModelPlanar() if planar else pin.JointModelFreeFlyer()
    oid = model.addJoint(0, joint, pin.SE3.Identity(), OBJECT_JOINT)
    model.appendBodyToJoint(oid, object_inertia(obj), pin.SE3.Identity())
    model.addFrame(pin.Frame(OBJECT_JOINT, oid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
    layouts = tuple(_layout(model, spec) for spec in arms)
    return CellModel(model, layouts, oid, int(model.idx_qs[oid]), int(model.idx_vs[oid]), planar)


def _layout(model: pin.Model, spec: ArmSpec) -> ArmLayout:
    names = [n for n in spec.model.names[1:]]
    ids = [model.getJointId(n) for n in names]
    rail_q = rail_v = -1
    if spec.rail:
        if spec.rail not in names:
            raise ConfigError(f"arm {spec.name!r}: no rail joint {spec.rail!r}", key="rail",
                              value=spec.rail, expected=f"one of {names}")
        rid = model.getJointId(spec.rail)
        rail_q, rail_v = int(model.idx_qs[rid]), int(model.idx_vs[rid])
        ids.remove(rid)
    if not model.existFrame(spec.tool_frame):
        raise ConfigError(f"arm {spec.name!r}: no tool frame {spec.tool_frame!r}",
                          key="tool_frame", value=spec.tool_frame, expected="a frame of the arm")
    fid = model.getFrameId(spec.tool_frame)
    frame = model.frames[fid]
    for a, b in itertools.pairwise(ids):
        if model.idx_qs[b] != model.idx_qs[a] + 1 or model.nqs[a] != 1:
            raise ConfigError(f"arm {spec.name!r}: joints must be 1-DOF and contiguous",
                              key="model", value=names, expected="a serial chain")
    qs, vs = int(model.idx_qs[ids[0]]), int(model.idx_vs[ids[0]])
    dof = len(ids)
    return ArmLayout(
        name=spec.name, dof=dof, q_start=qs, v_start=vs, rail_q=rail_q, rail_v=rail_v,
        tool_joint=int(frame.parentJoint), tool_frame=int(fid),
        tool_placement=pin.SE3(frame.placement),
        lower=np.array(model.lowerPositionLimit[qs:qs + dof]),
        upper=np.array(model.upperPositionLimit[qs:qs + dof]),
    )
