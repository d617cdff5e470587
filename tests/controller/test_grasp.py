"""controller.grasp: W (2.11), W⁺ (2.16), the modified W (4.10)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import frames, presets
from controller.grasp import NO_X_MOMENT, Grasp, grasp_matrix, pseudo_inverse
from wamcell.errors import ConfigError, ControlError

point = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


def grasp_at(*points: np.ndarray) -> Grasp:
    return Grasp(tuple(frames.transform(np.eye(3), p) for p in points))


@settings(max_examples=60)
@given(point, point)
def test_w_times_w_pinv_is_identity(p1: np.ndarray, p2: np.ndarray) -> None:
    w = grasp_matrix([p1, p2])
    assert np.allclose(w @ pseudo_inverse(w), np.eye(6), atol=1e-9)


def test_w_sums_forces_and_moments_2_8() -> None:
    p1, p2 = np.array([-0.6, 0.1, 0.0]), np.array([0.6, 0.0, 0.2])
    f1, m1, f2, m2 = np.array([1.0, 2, 3]), np.array([0.1, 0, 0]), np.array([0, -1.0, 4]), np.zeros(3)
    total = grasp_matrix([p1, p2]) @ np.concatenate([f1, m1, f2, m2])
    assert np.allclose(total[:3], f1 + f2)
    assert np.allclose(total[3:], np.cross(p1, f1) + np.cross(p2, f2) + m1 + m2)


def test_symmetric_grasp_splits_the_load_evenly() -> None:
    g = grasp_at(np.array([-0.605, 0.0, 0.0]), np.array([0.605, 0.0, 0.0]))
    weight = np.array([0.0, 0.0, 1.72 * 9.81, 0.0, 0.0, 0.0])
    f_cmd = g.split(weight)
    assert np.allclose(f_cmd[:6], f_cmd[6:])
    assert np.allclose(f_cmd[:6], weight / 2)


def test_split_is_the_minimum_norm_solution_and_reproduces_the_wrench() -> None:
    g = presets.EXPERIMENT_1_GRASP
    wrench = np.array([3.0, -2.0, 16.9, 0.4, 1.0, -0.3])
    f_cmd = g.split(wrench)
    assert np.allclose(g.w @ f_cmd, wrench)
    # any other solution differs by a nullspace vector and is longer
    null = np.linalg.svd(g.w)[2][6:]
    assert np.linalg.norm(f_cmd + null[0]) > np.linalg.norm(f_cmd)
    assert np.allclose(np.concatenate([g.arm_block(0), g.arm_block(1)]), g.w_pinv)


def test_modified_grasp_matrix_relays_no_x_moment_4_10() -> None:
    g = presets.EXPERIMENT_2_GRASP
    assert np.allclose(g.w[3:, 3:6], np.diag(NO_X_MOMENT))
    assert np.allclose(g.w[3:, 9:12], np.diag(NO_X_MOMENT))
    assert np.allclose(g.w @ g.w_pinv, np.eye(6))
    f_cmd = g.split(np.array([1.0, 2.0, 3.0, 0.5, -0.2, 0.1]))
    assert f_cmd[3] == pytest.approx(0.0) and f_cmd[9] == pytest.approx(0.0)


def test_modified_grasp_on_the_x_axis_loses_rank() -> None:
    """(4.10) on grasps along ^O x leaves nothing to make an x moment with."""
    tools = (frames.transform(np.eye(3), [-0.6, 0, 0]), frames.transform(np.eye(3), [0.6, 0, 0]))
    with pytest.raises(ControlError):
        Grasp(tools, moment_masks=(NO_X_MOMENT, NO_X_MOMENT))


def test_grasp_geometry_reads_the_printed_matrices_as_tool_in_object() -> None:
    g = presets.EXPERIMENT_2_GRASP
    assert np.allclose(g.points[0], [0.0, 0.5, 0.0])  # 4.2.2: left grasp 0.5 m along +^O y
    assert np.allclose(g.points[1], 0.0)
    assert np.allclose(g.tool_object[0] @ g.object_tool[0], np.eye(4))


def test_bad_grasp_input_raises() -> None:
    with pytest.raises(ConfigError):
        Grasp((np.eye(3),))
    bad = np.eye(4)
    bad[:3, :3] = pin.exp3(np.array([0.0, 0.0, 1.0])) * 2
    with pytest.raises(ConfigError):
        Grasp((bad,))
    with pytest.raises(ControlError):
        grasp_at(np.zeros(3)).arm_block(1)
    with pytest.raises(ConfigError):
        grasp_matrix([np.zeros(3)], [np.ones(3), np.ones(3)])
