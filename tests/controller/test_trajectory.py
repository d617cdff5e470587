"""controller.trajectory: corrected quintic (A.5)-(A.12), waypoints with pauses, TOML files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import frames
from controller.trajectory import (
    CartesianTrajectory,
    JointTrajectory,
    PiecewiseQuintic,
    Waypoint,
    load_trajectory,
    quintic_coefficients,
    quintic_eval,
    trajectory_from_mapping,
)
from wamcell.errors import ConfigError

num = st.floats(-10, 10)


@settings(max_examples=80)
@given(st.tuples(num, num, num, num, num, num), st.floats(0.1, 10))
def test_quintic_meets_all_six_boundary_conditions(
    bc: tuple[float, float, float, float, float, float], tf: float
) -> None:
    p0, p1, v0, v1, a0, a1 = bc
    c = quintic_coefficients(p0, p1, tf, v0=v0, v1=v1, a0=a0, a1=a1)
    start, end = quintic_eval(c, 0.0), quintic_eval(c, tf)
    scale = 1 + abs(p0) + abs(p1) + (abs(v0) + abs(v1)) * tf + (abs(a0) + abs(a1)) * tf**2
    assert np.allclose([x[0] for x in start], [p0, v0, a0], atol=1e-9 * scale)
    assert np.allclose([x[0] for x in end], [p1, v1, a1], atol=1e-8 * scale / min(tf, 1) ** 2)


def test_rest_to_rest_is_the_10_15_6_profile() -> None:
    c = quintic_coefficients(1.0, 3.0, 2.0)
    for s in (0.25, 0.5, 0.8):
        p, _, _ = quintic_eval(c, 2.0 * s)
        assert p[0] == pytest.approx(1.0 + 2.0 * (10 * s**3 - 15 * s**4 + 6 * s**5))


def test_printed_a9_and_a6_violate_the_boundary_conditions() -> None:
    """(A.9) a2 = a1/2 = V0/2 gives P''(0) = V0, not A0; (A.6)'s 5 a4 t⁵ is not dP/dt."""
    v0 = 1.0
    c = quintic_coefficients(0.0, 1.0, 1.0, v0=v0)
    assert quintic_eval(c, 0.0)[2][0] == pytest.approx(0.0)  # A0 = 0 met
    assert 2 * (v0 / 2) != pytest.approx(0.0)  # the printed a2 would start with P'' = 1
    t = 0.7
    printed_v = 5 * c[4] * t**5 + 4 * c[4] * t**3 + 3 * c[3] * t**2 + 2 * c[2] * t + c[1]
    h = 1e-6
    true_v = (quintic_eval(c, t + h)[0] - quintic_eval(c, t - h)[0]) / (2 * h)
    assert quintic_eval(c, t)[1][0] == pytest.approx(true_v[0], rel=1e-6)
    assert printed_v[0] != pytest.approx(true_v[0], rel=1e-3)


def test_waypoints_with_pauses() -> None:
    path = PiecewiseQuintic.through([0.0, 0.0], [Waypoint(np.array([1.0, 2.0]), 2.0, pause=1.0),
                                                Waypoint(np.array([0.0, 0.0]), 1.0)], 0.5)
    assert path.end == pytest.approx(4.5)
    for t, expect in ((0.0, [0, 0]), (0.5, [0, 0]), (2.5, [1, 2]), (3.2, [1, 2]), (4.5, [0, 0]),
                      (9.0, [0, 0]), (-1.0, [0, 0])):
        p, v, a = path.sample(t)  # every one of these instants is at rest
        assert np.allclose(p, expect), t
        assert np.allclose(v, 0.0, atol=1e-12) and np.allclose(a, 0.0, atol=1e-9), t
    _, v_mid, _ = path.sample(1.5)
    assert np.all(v_mid > 0)


def test_cartesian_samples_are_consistent() -> None:
    traj = CartesianTrajectory(PiecewiseQuintic.through(
        [0.0, 0.0, 0.6, 0.0, 0.0, 0.0], [Waypoint(np.array([0.0, 0.8, 0.0, 0.2, -0.1, 0.5]), 4.0)]))
    t, h = 1.3, 1e-5
    s0, s1 = traj.sample(t), traj.sample(t + h)
    assert np.allclose((s1.pose[:3, 3] - s0.pose[:3, 3]) / h, s0.twist[:3], atol=1e-4)
    assert np.allclose(pin.log3(s1.pose[:3, :3] @ s0.pose[:3, :3].T) / h, s0.twist[3:], atol=1e-4)
    assert np.allclose((s1.twist - s0.twist) / h, s0.accel, atol=1e-3)
    end = traj.sample(4.0)
    assert np.allclose(end.pose, frames.transform(frames.rpy_matrix([0.2, -0.1, 0.5]), [0, 0.8, 0]))
    assert traj.duration == 4.0


def test_load_trajectory_file(tmp_path: Path) -> None:
    f = tmp_path / "exp1.toml"
    f.write_text("""
[trajectory]
kind = "cartesian"
start = [0.0, 0.0, 0.6, 0.0, 0.0, 0.0]
initial_pause = 1.0
[[trajectory.waypoints]]
to = [0.0, 0.8, 0.0, 0.0, 0.0, 0.0]
duration = 6.0
pause = 2.0
""")
    traj = load_trajectory(f)
    assert isinstance(traj, CartesianTrajectory)
    assert traj.duration == 9.0
    assert np.allclose(traj.sample(7.0).pose[:3, 3], [0.0, 0.8, 0.0])
    joint = trajectory_from_mapping({"kind": "joint", "start": [0.0] * 7,
                                     "waypoints": [{"to": [0.1] * 7, "duration": 1.0}]})
    assert isinstance(joint, JointTrajectory)
    assert np.allclose(joint.sample(1.0)[0], 0.1)


@pytest.mark.parametrize("table, key", [
    ({"kind": "polar", "start": [0] * 6}, "trajectory.kind"),
    ({"start": [0] * 5}, "trajectory.start"),
    ({"start": [0] * 6, "waypoints": [{"to": [0] * 6, "duration": 0}]},
     "trajectory.waypoints[0].duration"),
    ({"start": [0] * 6, "waypoints": [{"to": [0] * 6, "duration": 1, "pause": -1}]},
     "trajectory.waypoints[0].pause"),
    ({"start": [0] * 6, "waypoints": [{"to": [0] * 3, "duration": 1}]}, "trajectory.waypoints[0].to"),
    ({"start": [0] * 6, "waypoints": [{"to": [0] * 6, "duration": "1"}]}, "duration"),
    ({"start": [0] * 6, "waypoints": {"to": 1}}, "trajectory.waypoints"),
])
def test_bad_files_name_the_key(table: dict[str, object], key: str) -> None:
    with pytest.raises(ConfigError) as info:
        trajectory_from_mapping(table, "x.toml")
    assert info.value.key == key
    assert "x.toml" in str(info.value)


def test_unreadable_file_raises_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        load_trajectory(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[trajectory\n")
    with pytest.raises(ConfigError):
        load_trajectory(bad)
    other = tmp_path / "other.toml"
    other.write_text("[other]\n")
    with pytest.raises(ConfigError):
        load_trajectory(other)
