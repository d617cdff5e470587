"""Inverse kinematics for setting a scene up: put an arm's tool frame at a pose.

Damped least squares (Levenberg-Marquardt) on the 6-D pose error log(T_tool⁻¹·T_target),
within the joint limits, from a list of deterministic starting postures. Only for initial
conditions (the hands at their grasp poses at t = 0); the controller has its own maths.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from emulators.plant.assembly import ArmLayout
from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]


def reach(model: pin.Model, layout: ArmLayout, q: Vector, target: pin.SE3,
          seeds: Sequence[Sequence[float]], *, tol: float = 1e-9, iters: int = 300) -> Vector:
    """A configuration (copy of ``q`` with arm ``layout``'s joints changed) whose tool frame is
    at ``target`` (world), to ``tol`` (m / rad). The rail stays where ``q`` has it. Of the
    solutions found from ``seeds``, the one farthest from the joint limits wins (a posture on
    a hard stop would start the scene leaning on it).

    Raises ConfigError if no seed converges (the pose is out of reach or beyond the limits).
    """
    data = model.createData()
    s = layout.q_slice
    mid, half = (layout.lower + layout.upper) / 2, (layout.upper - layout.lower) / 2
    best_err, best = np.inf, q.copy()
    found: list[tuple[float, Vector]] = []
    for seed in seeds:
        qi = q.copy()
        qi[s] = np.clip(np.asarray(seed, dtype=np.float64), layout.lower, layout.upper)
        for it in range(iters):
            pin.framesForwardKinematics(model, data, qi)
            err = pin.log6(data.oMf[layout.tool_frame].actInv(target)).vector
            centring = it < iters // 2
            if float(np.linalg.norm(err)) < tol and not centring:
                break
            jac = pin.computeFrameJacobian(model, data, qi, layout.tool_frame,
                                           pin.ReferenceFrame.LOCAL)[:, layout.v_slice]
            jinv = jac.T @ np.linalg.inv(jac @ jac.T + 1e-6 * np.eye(6))
            step = jinv @ err
            if centring:  # first half: also drift to mid-range in the task's nullspace
                centre = 0.1 * (mid - qi[s]) * (np.min(half) / half) ** 2
                step += (np.eye(layout.dof) - np.linalg.pinv(jac) @ jac) @ centre
            qi[s] = np.clip(qi[s] + step, layout.lower, layout.upper)
        pin.framesForwardKinematics(model, data, qi)
        e = float(np.linalg.norm(pin.log6(data.oMf[layout.tool_frame].actInv(target)).vector))
        if e < tol:
            margin = float(np.min(np.minimum(qi[s] - layout.lower, layout.upper - qi[s])))
            found.append((margin, qi))
        elif e < best_err:
            best_err, best = e, qi
    if found:
        return max(found, key=lambda mq: mq[0])[1]
    raise ConfigError(f"{layout.name}: tool pose out of reach (best error {best_err:.3g}) at\n"
                      f"{target}", key=f"{layout.name}.q0", value=best[s].tolist(),
                      expected="a reachable grasp pose, or explicit q0")
