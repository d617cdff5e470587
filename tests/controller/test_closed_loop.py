"""The law in closed loop on the pinocchio WAM: one arm carries the object alone (W is then
square), its rail is locked (``rail_active=False``), and the joints see a little viscous
friction (the thesis relies on friction for nullspace damping). The object must settle at the
target — the signs of the whole chain (error, stiffness, W⁺, frames, Jᵀ, RNE) are physically
right — while the nullspace moves the arm towards its secondary set point."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from controller import frames, presets
from controller.grasp import Grasp
from controller.law import ArmState, CellArm, Gains, compute, estimate_object
from controller.model import TOOL_FRAME, build_wam_pin_model, wam7
from controller.nullspace import NullspaceGains
from controller.object_model import ObjectParams
from controller.object_pose import ObjectTarget
from controller.rail import Side

Q0 = np.array([0.1, -0.3, 0.05, 2.6, 0.1, -0.75, 0.2])
D = 1.8728
OBJ = ObjectParams(1.0, np.diag([0.002, 0.02, 0.02]))
T_TOOL_OBJECT = frames.transform(np.eye(3), [0.0, 0.0, 0.05])  # object 5 cm beyond the tool


def plant_with_object() -> tuple[pin.Model, pin.Data]:
    model = build_wam_pin_model(hand=True)
    tool = model.frames[model.getFrameId(TOOL_FRAME)]
    placement = tool.placement * pin.SE3(T_TOOL_OBJECT)
    body = placement.act(pin.Inertia(OBJ.mass, np.zeros(3), OBJ.inertia))
    model.appendBodyToJoint(tool.parentJoint, body, pin.SE3.Identity())
    return model, model.createData()


def run(gains: Gains, offset: np.ndarray, seconds: float, dt: float = 0.001
        ) -> tuple[list[np.ndarray], np.ndarray]:
    grasp = Grasp((frames.inverse(T_TOOL_OBJECT),))
    arm = CellArm(Side.LEFT, 0, grasp, OBJ, wam7(hand=True))
    model, data = plant_with_object()
    q, qd = Q0.copy(), np.zeros(7)
    start = estimate_object(ArmState(q, qd, D), arm).pose
    t_des = frames.transform(pin.exp3(offset[3:]) @ start[:3, :3], start[:3, 3] + offset[:3])
    target = ObjectTarget.at_rest(t_des)
    errors = []
    for _ in range(int(seconds / dt)):
        cmd = compute(ArmState(q, qd, D), target, gains, arm)
        errors.append(cmd.diagnostics.error)
        qdd = pin.aba(model, data, q, qd, cmd.tau - 0.3 * qd)
        qd = qd + dt * qdd
        q = q + dt * qd
    return errors, q


def test_object_settles_at_the_target() -> None:
    gains = Gains(presets.EXPERIMENT_1_STIFFNESS, np.array([30.0, 30.0, 30.0, 0.5, 0.5, 0.5]),
                  rail_active=False)
    offset = np.array([0.03, -0.02, 0.025, 0.0, 0.0, 0.15])
    errors, _ = run(gains, offset, 2.5)
    assert np.allclose(errors[0], np.r_[offset[:3], np.sin(0.15) * np.array([0.0, 0.0, 1.0])],
                       atol=1e-9)
    final = errors[-1]
    assert np.linalg.norm(final[:3]) < 2e-3  # from 4.4 cm to under 2 mm
    assert np.linalg.norm(final[3:]) < 0.01
    # while far from the target the stiffness force stays at or below Fmax (2.27)
    assert np.all(np.abs(np.array(errors)[:, :3]) <= np.abs(offset[:3]) * 1.5 + 1e-3)


def test_constant_stiffness_also_settles() -> None:
    const = replace(Gains(presets.EXPERIMENT_1_STIFFNESS, np.array([30.0] * 3 + [0.5] * 3),
                          rail_active=False), stiffness=presets.EXPERIMENT_1_CONSTANT)
    errors, _ = run(const, np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]), 1.5)
    assert np.linalg.norm(errors[-1][:3]) < 2e-3


def test_nullspace_moves_the_joint_without_disturbing_the_object() -> None:
    base = Gains(presets.EXPERIMENT_1_STIFFNESS, np.array([30.0] * 3 + [0.5] * 3), rail_active=False)
    gains = replace(base, nullspace=NullspaceGains(k_offset=0.0, k_joint=3.0, joint_des=0.4))
    errors, q = run(gains, np.zeros(6), 2.0)
    assert abs(q[4] - 0.4) < abs(Q0[4] - 0.4) / 3  # joint 5 went most of the way to 0.4 rad
    assert max(np.linalg.norm(e[:3]) for e in errors) < 3e-3  # the object hardly moved
