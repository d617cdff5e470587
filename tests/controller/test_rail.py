"""controller.rail: (3.3)/(3.4), the rail column (2.31)/(2.32), boundary springs (C.2), (3.5)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from controller.model import WamModel, build_wam_pin_model
from controller.rail import (
    RailLimits,
    Side,
    rail_boundary_force,
    rail_realised_force,
    rail_setpoint,
    station_base,
    station_base_home,
    system_jacobian_base,
    system_jacobian_tool,
)
from wamcell.errors import ConfigError, ControlError


def test_station_base_transforms_are_3_3_and_3_4() -> None:
    d = 1.2
    left = np.eye(4)
    left[0, 3] = d - 2.3728
    right = np.diag([-1.0, -1.0, 1.0, 1.0])
    right[0, 3] = 2.3728 - d
    assert np.allclose(station_base(Side.LEFT, d), left)
    assert np.allclose(station_base(Side.RIGHT, d), right)


def test_both_rails_move_their_base_along_their_own_x() -> None:
    for side in Side:
        t0, t1 = station_base(side, 0.0), station_base(side, 0.5)
        assert np.allclose(t1[:3, 3] - t0[:3, 3], 0.5 * t0[:3, 0])


def test_system_jacobian_matches_the_rail_model(
    wam: WamModel, random_q: Callable[[], np.ndarray]
) -> None:
    """[J_RTU, J] (2.31) against pinocchio's 8-DOF arm-on-rail, rooted at (3.4)."""
    model = build_wam_pin_model(rail=True, root_placement=station_base_home(Side.RIGHT))
    data = model.createData()
    q = random_q()
    j_s = pin.computeFrameJacobian(model, data, np.r_[0.4, q], model.getFrameId("tool"),
                                   pin.LOCAL_WORLD_ALIGNED)
    r_sb = station_base(Side.RIGHT, 0.4)[:3, :3]
    rot = np.kron(np.eye(2), r_sb)
    assert np.allclose(rot @ system_jacobian_base(wam.jacobian(q)), j_s)


def test_tool_frame_system_jacobian_2_32(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    q = random_q()
    r_bt = wam.fk(q)[:3, :3]
    jt = system_jacobian_tool(wam.jacobian(q), r_bt)
    assert np.allclose(jt[:3, 0], r_bt.T @ [1.0, 0.0, 0.0])  # rail column in tool axes
    v_tool = jt @ np.r_[0.3, np.ones(7)]
    v_base = system_jacobian_base(wam.jacobian(q)) @ np.r_[0.3, np.ones(7)]
    assert np.allclose(np.kron(np.eye(2), r_bt) @ v_tool, v_base)


def test_bad_arm_jacobian_shape_raises() -> None:
    with pytest.raises(ControlError):
        system_jacobian_base(np.zeros((6, 8)))


def test_boundary_springs_push_away_from_the_ends_at_3_n_per_mm() -> None:
    lim = RailLimits()
    assert rail_boundary_force(2.0, lim) == 0.0
    assert rail_boundary_force(lim.zone, lim) == pytest.approx(0.0, abs=1e-9)
    assert lim.zone == pytest.approx(0.2977, abs=1e-4)
    assert rail_boundary_force(0.1977, lim) == pytest.approx(300.0, rel=1e-3)  # 100 mm in
    assert rail_boundary_force(lim.upper - 0.1977, lim) == pytest.approx(-300.0, rel=1e-3)
    assert rail_boundary_force(-0.01, lim) > rail_boundary_force(0.0, lim) > 0


def test_rail_limits_validate() -> None:
    with pytest.raises(ConfigError):
        RailLimits(lower=0.0, upper=0.5)


def test_rail_setpoint_moves_with_the_force_and_round_trips() -> None:
    k = 1000.0
    x = rail_setpoint(1.0, 50.0, k)
    assert x == pytest.approx(1.05)  # +50 N along +d -> command 50 mm further along +d
    assert rail_realised_force(1.0, x, k) == pytest.approx(50.0)
    with pytest.raises(ControlError):
        rail_setpoint(1.0, 1.0, 0.0)
