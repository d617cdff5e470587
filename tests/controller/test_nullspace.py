"""controller.nullspace: the projector of B.3, (2.45)-(2.50), joint-limit springs (C.2)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from controller.model import WamModel
from controller.nullspace import (
    JointLimitSprings,
    NullspaceGains,
    project,
    projector,
    redundancy_torque,
)
from controller.rail import system_jacobian_base
from wamcell import wam_data
from wamcell.errors import ConfigError, ControlError


def test_projected_torque_produces_no_tool_wrench(
    wam: WamModel, random_q: Callable[[], np.ndarray], rng: np.random.Generator
) -> None:
    """(B.16): (Jᵀ)⁺ P τ = 0, i.e. J P τ = 0, for the 8-axis arm on its rail."""
    for _ in range(20):
        j8 = system_jacobian_base(wam.jacobian(random_q()))
        tau = rng.normal(size=8) * 10
        tau_n = project(j8, tau)
        assert np.allclose(j8 @ tau_n, 0.0, atol=1e-9)
        wrench = np.linalg.lstsq(j8.T, tau_n, rcond=None)[0]
        assert np.allclose(wrench, 0.0, atol=1e-8)
        assert np.allclose(projector(j8) @ tau, tau_n)


def test_projector_is_an_orthogonal_projection(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    p = projector(system_jacobian_base(wam.jacobian(random_q())))
    assert np.allclose(p @ p, p)
    assert np.allclose(p, p.T)
    assert np.linalg.matrix_rank(p) == 2  # 8 axes - 6 task dimensions


def test_projector_of_a_singular_jacobian_raises() -> None:
    with pytest.raises(ControlError):
        project(np.zeros((6, 8)), np.ones(8))


def test_redundancy_torques_drive_the_secondary_variables(
    wam: WamModel, random_q: Callable[[], np.ndarray]
) -> None:
    """(2.49): τ_Φ = J_Φᵀ K (Φ_des - Φ); a small step along τ_Φ reduces the Φ errors."""
    q = random_q()
    j = wam.jacobian(q)
    x_tool = wam.fk(q)[:3, 3]
    gains = NullspaceGains(k_offset=100.0, offset_des=x_tool[0] + 0.1, k_joint=0.0)
    tau = redundancy_torque(j, j[0], x_tool[0], q, gains)
    assert tau[0] == 0.0  # (2.47): the rail column cancels
    assert np.allclose(tau[1:], j[0] * 100.0 * 0.1)
    q2 = q + 1e-4 * tau[1:]
    assert wam.fk(q2)[0, 3] > x_tool[0]
    gains = NullspaceGains(k_offset=0.0, k_joint=2.0, joint_des=q[4] - 0.2)
    tau = redundancy_torque(j, j[0], x_tool[0], q, gains)
    assert np.allclose(tau, np.r_[np.zeros(5), -0.4, 0.0, 0.0])  # (2.48): entry 6 of [d, q]


def test_joint_limit_springs_engage_inside_the_margin() -> None:
    springs = JointLimitSprings.wam()
    inside = np.zeros(7)
    assert np.all(springs.torque(inside) == 0.0)
    q = np.array([lim.upper for lim in wam_data.JOINT_LIMITS])  # at every upper limit
    tau = springs.torque(q)
    assert np.allclose(tau, -springs.stiffness * 0.03)
    q = np.array([lim.lower for lim in wam_data.JOINT_LIMITS]) + 0.02  # 1 cm-rad into the zone
    assert np.allclose(springs.torque(q), springs.stiffness * 0.01)


def test_bad_nullspace_config_raises() -> None:
    with pytest.raises(ConfigError):
        NullspaceGains(joint_index=7)
    with pytest.raises(ConfigError):
        NullspaceGains(k_joint=-1.0)
    with pytest.raises(ConfigError):
        JointLimitSprings.wam(stiffness=[1.0] * 6)


def test_manipulability_objective_increases_manipulability(
    wam: WamModel, random_q: Callable[[], np.ndarray]
) -> None:
    """Chapter 5's option: the projected gradient P ∇w is an ascent direction of w."""
    from controller.manipulability import manipulability

    q = random_q()
    j = wam.jacobian(q)
    gains = NullspaceGains(k_offset=0.0, k_joint=0.0, k_manip=1.0)
    tau = project(j, redundancy_torque(j, j[0], 0.0, q, gains)[1:])  # the arm's own nullspace
    assert np.linalg.norm(tau) > 0
    w0 = manipulability(j)
    w1 = manipulability(wam.jacobian(q + 1e-3 * tau / np.linalg.norm(tau)))
    assert w1 > w0
