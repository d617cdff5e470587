"""controller.object_pose and pose_error: (2.19), the object twist, consensus, (2.22)-(2.26)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller import frames, pose_error
from controller.object_pose import ObjectEstimate, consensus, object_pose, object_twist
from wamcell.errors import ControlError


def test_object_pose_chains_2_19() -> None:
    a = frames.transform(np.eye(3), [-2.0, 0, 0])
    b = frames.transform(pin.exp3(np.array([0, 0, 0.5])), [0.3, 0.1, 0.6])
    c = frames.transform(pin.exp3(np.array([0.2, 0, 0])), [0, 0, 0.6])
    assert np.allclose(object_pose(a, b, c), a @ b @ c)


def test_object_twist_is_the_rigid_body_velocity() -> None:
    p_t, p_o = np.array([0.1, 0.2, 0.3]), np.array([0.7, 0.2, 0.3])
    twist = object_twist(np.array([0.0, 0, 0, 0, 0, 1.0]), p_t, p_o)
    assert np.allclose(twist, [0.0, 0.6, 0.0, 0, 0, 1.0])


def test_consensus_averages_two_chains() -> None:
    r = pin.exp3(np.array([0.0, 0.0, 0.3]))
    e1 = ObjectEstimate(frames.transform(np.eye(3), [0.0, 0.0, 0.6]), np.zeros(6))
    e2 = ObjectEstimate(frames.transform(r, [0.0, 0.008, 0.6]), np.ones(6))
    mean = consensus([e1, e2])
    assert np.allclose(mean.pose[:3, 3], [0.0, 0.004, 0.6])
    assert np.allclose(mean.pose[:3, :3], pin.exp3(np.array([0.0, 0.0, 0.15])))
    assert np.allclose(mean.twist, 0.5)
    assert np.allclose(consensus([e1, e2], [1.0, 0.0]).pose, e1.pose)
    with pytest.raises(ControlError):
        consensus([])
    with pytest.raises(ControlError):
        consensus([e1], [-1.0])


def test_pose_error_points_from_actual_to_desired() -> None:
    t_act = frames.transform(np.eye(3), [0.0, 0.0, 0.6])
    t_des = frames.transform(pin.exp3(np.array([0.0, 0.0, 0.01])), [0.01, 0.0, 0.6])
    e = pose_error.pose_error(t_des, t_act)
    assert np.allclose(e, [0.01, 0, 0, 0, 0, np.sin(0.01)])
    assert np.allclose(pose_error.twist_error(np.ones(6), np.zeros(6)), 1.0)


def test_angular_velocity_from_omega_2_25() -> None:
    w = np.array([0.3, -0.1, 0.2])
    r = pin.exp3(np.array([0.1, 0.4, 0.2]))
    assert np.allclose(pose_error.angular_velocity(r, frames.skew(w) @ r), w)
