"""controller.hessian: the corrected Hessian of B.4, J̇, and the joint accelerations."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from controller.hessian import jacobian_derivative, joint_accelerations, kinematic_hessian
from controller.model import WamModel
from wamcell.errors import ControlError


def test_hessian_matches_finite_differences(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    q = random_q()
    h = 1e-6
    hess = kinematic_hessian(wam.jacobian(q))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        num = (wam.jacobian(q + dq) - wam.jacobian(q - dq)) / (2 * h)
        assert np.allclose(hess[i], num, atol=1e-6), i


def test_printed_b25_is_wrong_below_the_diagonal(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    """(B.25) applied for i > j (a_i × (a_j × (p_e - p_j))) differs from the true derivative."""
    j = wam.jacobian(random_q())
    hess = kinematic_hessian(j)
    printed = np.cross(j[3:, 5], j[:3, 1])  # i = 5 > j = 1
    assert not np.allclose(hess[5, :3, 1], printed)


def test_jacobian_derivative(wam: WamModel, random_q: Callable[[], np.ndarray],
                             rng: np.random.Generator) -> None:
    q, qd = random_q(), rng.normal(size=7)
    j = wam.jacobian(q)
    jd = jacobian_derivative(j, qd)
    assert np.allclose(jd, np.einsum("i,iab->ab", qd, kinematic_hessian(j)))
    model, data = wam.pin_model, wam.pin_model.createData()
    pin.computeJointJacobiansTimeVariation(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    jd_pin = pin.getFrameJacobianTimeVariation(model, data, model.getFrameId("tool"),
                                               pin.LOCAL_WORLD_ALIGNED)
    assert np.allclose(jd, jd_pin, atol=1e-9)


def test_joint_accelerations_realise_the_task_acceleration(
    wam: WamModel, random_q: Callable[[], np.ndarray], rng: np.random.Generator
) -> None:
    """q̈ = J⁺(ẍ - J̇ q̇) gives J q̈ + J̇ q̇ = ẍ (B.23 corrected)."""
    q, qd, xdd = random_q(), rng.normal(size=7), rng.normal(size=6)
    j = wam.jacobian(q)
    jd = jacobian_derivative(j, qd)
    qdd = joint_accelerations(j, jd, qd, xdd)
    assert np.allclose(j @ qdd + jd @ qd, xdd)
    with pytest.raises(ControlError):
        joint_accelerations(np.zeros((6, 7)), jd, qd, xdd)
