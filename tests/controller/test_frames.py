"""controller.frames: skew/cross, the B.1 rotation error, RPY (A.13) and its rates, averaging."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import frames

vec3 = st.lists(st.floats(-3, 3), min_size=3, max_size=3).map(np.array)


@given(vec3, vec3)
def test_cross_and_skew_agree_with_numpy(a: np.ndarray, b: np.ndarray) -> None:
    assert np.allclose(frames.cross(a, b), np.cross(a, b))
    assert np.allclose(frames.skew(a) @ b, np.cross(a, b))


def test_inverse_undoes_a_transform() -> None:
    t = frames.transform(pin.exp3(np.array([0.3, -0.2, 1.0])), [1.0, 2.0, 3.0])
    assert np.allclose(frames.inverse(t) @ t, np.eye(4))


@settings(max_examples=50)
@given(vec3)
def test_rotation_error_is_sin_theta_times_axis(v: np.ndarray) -> None:
    """∂ (2.24) for R_des = exp(v) R_act is sin|v| v/|v|: the rotation from actual to desired."""
    r_act = pin.exp3(np.array([0.4, -1.0, 0.2]))
    r_des = pin.exp3(v) @ r_act
    theta = float(np.linalg.norm(v))
    expected = np.zeros(3) if theta == 0 else np.sin(theta) * v / theta
    assert np.allclose(frames.rotation_error(r_des, r_act), expected, atol=1e-12)


def test_rotation_error_equals_the_sum_of_column_crosses() -> None:
    """(B.8): ½ (n_a × n_d + o_a × o_d + a_a × a_d)."""
    ra, rd = pin.exp3(np.array([0.1, 0.5, -0.3])), pin.exp3(np.array([-0.4, 0.2, 0.9]))
    b8 = 0.5 * sum(np.cross(ra[:, k], rd[:, k]) for k in range(3))
    assert np.allclose(frames.rotation_error(rd, ra), b8)


def test_rpy_matrix_is_a13() -> None:
    roll, pitch, yaw = 0.3, -0.7, 1.9  # γ, β, α
    ca, sa, cb, sb, cg, sg = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch),
                              np.cos(roll), np.sin(roll))
    a13 = np.array([
        [ca * cb, ca * sb * sg - sa * cg, ca * sb * cg + sa * sg],
        [sa * cb, sa * sb * sg + ca * cg, sa * sb * cg - ca * sg],
        [-sb, cb * sg, cb * cg],
    ])
    assert np.allclose(frames.rpy_matrix([roll, pitch, yaw]), a13)
    assert np.allclose(frames.matrix_rpy(a13), [roll, pitch, yaw])


def test_rpy_rates_give_the_angular_velocity_and_acceleration() -> None:
    """ω and α from RPY rates match finite differences of R(t)."""
    def rpy(t: float) -> np.ndarray:
        return np.array([0.3 * t, -0.2 + 0.5 * t**2, 1.0 - 0.7 * t])

    def rpy_d(t: float) -> np.ndarray:
        return np.array([0.3, t, -0.7])

    t, h = 0.6, 1e-6
    omega, alpha = frames.rpy_angular_velocity_acceleration(rpy(t), rpy_d(t), [0.0, 1.0, 0.0])
    r0, r1 = frames.rpy_matrix(rpy(t)), frames.rpy_matrix(rpy(t + h))
    assert np.allclose(pin.log3(r1 @ r0.T) / h, omega, atol=1e-5)
    w1, _ = frames.rpy_angular_velocity_acceleration(rpy(t + h), rpy_d(t + h), [0.0, 1.0, 0.0])
    assert np.allclose((w1 - omega) / h, alpha, atol=1e-4)


def test_average_rotation_is_the_geodesic_midpoint() -> None:
    r0 = pin.exp3(np.array([0.2, 0.1, 0.0]))
    step = np.array([0.0, 0.0, 0.8])
    r1 = r0 @ pin.exp3(step)
    mid = frames.average_rotation([r0, r1], [1.0, 1.0])
    assert np.allclose(mid, r0 @ pin.exp3(step / 2))
    assert np.allclose(frames.average_rotation([r0, r1], [1.0, 3.0]), r0 @ pin.exp3(0.75 * step))


def test_float_rpy_rates_match_the_array_version() -> None:
    rpy, rpy_d, rpy_dd = [0.3, -0.6, 1.2], [0.2, -0.4, 0.9], [1.0, 0.5, -2.0]
    w, a = frames.rpy_angular_velocity_acceleration(rpy, rpy_d, rpy_dd)
    wf, af = frames.rpy_rates_to_angular(rpy, rpy_d, rpy_dd)
    assert np.allclose(w, wf) and np.allclose(a, af)
