"""The grasps and the stand: which rigid constraints hold the object, and what they carry.

Each hand's grasp is a rigid constraint between the object and the hand's tool frame: 6-D
for the WAM hands (thesis 3.1: "simple rigid grasps"), a 3-D pin for the planar cell (4.1.1:
the hands impart forces, no moments). Zero compliance: pinocchio's constrained dynamics
solves the closed chain exactly at acceleration level; the position/velocity drift of the
constraint is pulled back by Baumgarte stabilisation, a = -ω²·e - 2ω·ė (critically damped,
ω = ``GraspConfig.baumgarte_omega``). A grasp is engaged where the hand is: the constraint
holds the current relative pose of tool frame and object (the real grasp), after checking
it is within the capture tolerance of the nominal grasp.

The stand is a 6-D constraint of the object to the world. It holds the object while fewer
than two hands hold it; the second hand lifts it off; when the last hand lets go the stand
takes the object back where it is, at rest (the operator catches it: the thesis never
releases the object in motion).

Constraint forces (``contact_force``) are spatial forces on the *object* at the constraint
frame, in that frame's axes, i.e. the wrench each hand applies to the object at its tool frame.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from emulators.plant.assembly import CellModel
from emulators.plant.config import GraspConfig, Pose
from emulators.plant.geometry import pose_matrix
from wamcell.errors import DeviceError

Vector = npt.NDArray[np.float64]

#: DeviceError code when a hand cannot close on the object (too far from its grasp pose)
GRASP_OUT_OF_REACH = 1


class GraspSet:
    """Active constraints of the object (hands by arm index, and the stand)."""

    def __init__(self, cell: CellModel, model: pin.Model, data: pin.Data, cfg: GraspConfig,
                 nominal: tuple[Pose, ...]) -> None:
        self._cell, self._model, self._data, self._cfg = cell, model, data, cfg
        self._nominal = [pin.SE3(pose_matrix(p)) for p in nominal]
        self._hand_type = pin.ContactType.CONTACT_3D if cell.planar else pin.ContactType.CONTACT_6D
        self._hands: list[pin.RigidConstraintModel | None] = [None] * len(cell.arms)
        self._stand: pin.RigidConstraintModel | None = None
        self.models = pin.StdVec_RigidConstraintModel()
        self.datas = pin.StdVec_RigidConstraintData()
        self._order: list[int] = []  # arm index per active constraint, -1 for the stand

    @property
    def active(self) -> bool:
        return len(self._order) > 0

    def engaged(self, arm: int) -> bool:
        return self._hands[arm] is not None

    @property
    def stand_holds(self) -> bool:
        return self._stand is not None

    def _baumgarte(self, cm: pin.RigidConstraintModel) -> pin.RigidConstraintModel:
        w = self._cfg.baumgarte_omega
        cm.m_baumgarte_parameters.Kp = w * w
        cm.m_baumgarte_parameters.Kd = 2.0 * w
        return cm

    def _object_pose(self) -> pin.SE3:
        return pin.SE3(self._data.oMi[self._cell.object_joint])

    def tool_in_object(self, arm: int, q: Vector) -> pin.SE3:
        """Where arm ``arm``'s tool frame is in the object frame now."""
        pin.forwardKinematics(self._model, self._data, q)
        layout = self._cell.arms[arm]
        o_m_tool = self._data.oMi[layout.tool_joint] * layout.tool_placement
        return self._object_pose().actInv(o_m_tool)

    def engage(self, arm: int, q: Vector) -> None:
        """Close hand ``arm`` on the object where it is; DeviceError if out of capture range."""
        if self._hands[arm] is not None:
            return
        layout = self._cell.arms[arm]
        rel = self.tool_in_object(arm, q)
        if arm < len(self._nominal):
            err = self._nominal[arm].actInv(rel)
            dist = float(np.linalg.norm(err.translation))
            ang = 0.0 if self._cell.planar else float(np.linalg.norm(pin.log3(err.rotation)))
            if dist > self._cfg.capture_distance or ang > self._cfg.capture_angle:
                raise DeviceError(GRASP_OUT_OF_REACH,
                                  f"hand is {dist:.3f} m / {ang:.3f} rad from its grasp pose "
                                  f"(capture {self._cfg.capture_distance} m / "
                                  f"{self._cfg.capture_angle} rad)", device=f"{layout.name} hand")
        cm = pin.RigidConstraintModel(self._hand_type, self._model, self._cell.object_joint, rel,
                                      layout.tool_joint, layout.tool_placement,
                                      pin.ReferenceFrame.LOCAL)
        self._hands[arm] = self._baumgarte(cm)
        if sum(h is not None for h in self._hands) >= 2:
            self._stand = None
        self._rebuild()

    def release(self, arm: int, q: Vector, v: Vector) -> None:
        """Open hand ``arm``; if no hand holds the object any more, the stand takes it at rest."""
        if self._hands[arm] is None:
            return
        self._hands[arm] = None
        if all(h is None for h in self._hands) and self._cfg.stand:
            self.hold_on_stand(q)
            v[self._cell.object_v:] = 0.0
        self._rebuild()

    def hold_on_stand(self, q: Vector) -> None:
        """Fix the object to the world at its current pose."""
        pin.forwardKinematics(self._model, self._data, q)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, self._model,
                                      self._cell.object_joint, pin.SE3.Identity(), 0,
                                      self._object_pose(), pin.ReferenceFrame.LOCAL)
        self._stand = self._baumgarte(cm)
        self._rebuild()

    def _rebuild(self) -> None:
        self.models = pin.StdVec_RigidConstraintModel()
        self.datas = pin.StdVec_RigidConstraintData()
        self._order = []
        for i, cm in enumerate(self._hands):
            if cm is not None:
                self.models.append(cm)
                self._order.append(i)
        if self._stand is not None:
            self.models.append(self._stand)
            self._order.append(-1)
        for cm in self.models:
            self.datas.append(cm.createData())
        if self._order:
            pin.initConstraintDynamics(self._model, self._data, self.models, self.datas)

    def hand_wrench_local(self, arm: int) -> Vector:
        """Last wrench of hand ``arm`` on the object at its grasp frame, in that frame, 6-vector
        (force N, moment N·m); zeros if the hand is open."""
        if arm not in self._order:
            return np.zeros(6)
        f = self.datas[self._order.index(arm)].contact_force
        return np.concatenate([f.linear, f.angular])

    def hand_frame(self, arm: int) -> pin.SE3 | None:
        """World pose of hand ``arm``'s grasp frame on the object (None if open)."""
        return self.hand_frame_on(arm, self._object_pose())

    def hand_frame_on(self, arm: int, object_pose: pin.SE3) -> pin.SE3 | None:
        """:meth:`hand_frame` with the object at ``object_pose`` (e.g. the data's own ``oMi``
        of the object after a forward kinematics: no copy of it needed); None if open."""
        if arm not in self._order:
            return None
        cm = self.models[self._order.index(arm)]
        return object_pose * cm.joint1_placement

    def drift(self) -> float:
        """Largest constraint position error now (m for translation, rad for rotation)."""
        worst = 0.0
        for cm in self.models:
            o1 = self._data.oMi[cm.joint1_id] * cm.joint1_placement
            o2 = self._data.oMi[cm.joint2_id] * cm.joint2_placement
            err = o1.actInv(o2)
            worst = max(worst, float(np.linalg.norm(err.translation)))
            if cm.type == pin.ContactType.CONTACT_6D:
                worst = max(worst, float(np.linalg.norm(pin.log3(err.rotation))))
        return worst
