"""controller.kalman: the lean filter equals filterpy's, and beats differencing of counts."""

from __future__ import annotations

import numpy as np
import pytest

from controller.kalman import (
    FilterpyReference,
    KalmanParams,
    KalmanState,
    covariance,
    from_counts,
    initial_state,
    kalman_step,
    quantise,
)
from wamcell.errors import ConfigError

DT = 0.002
MOTOR_QUANTUM = 2 * np.pi / 4096  # 3.1.2: 0.00153 rad per count


def trajectory(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Three channels: a slow sine, a ramp and rest; positions and velocities."""
    pos = np.stack([3.0 * np.sin(2 * np.pi * 0.5 * t), 2.0 * t, 0.1 + 0 * t], axis=1)
    vel = np.stack([3.0 * np.pi * np.cos(2 * np.pi * 0.5 * t), 2.0 + 0 * t, 0 * t], axis=1)
    return pos, vel


def test_measurement_variance_is_uniform_quantisation() -> None:
    p = KalmanParams(DT, np.full(3, MOTOR_QUANTUM), np.full(3, 1e3))
    assert np.allclose(p.r, MOTOR_QUANTUM**2 / 12)


def test_counts_become_positions() -> None:
    params = KalmanParams(DT, np.array([MOTOR_QUANTUM, 1 / 167954]), np.ones(2))
    assert np.allclose(from_counts(params, [4096, 167954]), [2 * np.pi, 1.0])


def test_fast_path_equals_filterpy() -> None:
    params = KalmanParams(DT, np.array([MOTOR_QUANTUM, 1e-3, 1 / 167954]), np.array([1e3, 50.0, 5.0]))
    t = np.arange(0, 1.0, DT)
    pos, _ = trajectory(t)
    z = quantise(pos, params.quantum)
    ref = FilterpyReference(params, z[0])
    state = initial_state(params, z[0])
    for zk in z[1:]:
        state = kalman_step(params, state, zk)
        rp, rv = ref.step(zk)
        assert np.allclose(state.pos, rp, rtol=1e-9, atol=1e-12)
        assert np.allclose(state.vel, rv, rtol=1e-7, atol=1e-9)
    mine = covariance(params, state)
    for i, cov in enumerate(ref.covariances()):
        assert np.allclose([cov[0, 0], cov[0, 1], cov[1, 1]], mine[:, i], rtol=1e-6)


def test_gain_table_converges_and_then_stays_constant() -> None:
    params = KalmanParams(DT, np.full(2, MOTOR_QUANTUM), np.array([10.0, 1e3]))
    rows = params.gain0.shape[0]
    assert 10 < rows < 200_000
    state = KalmanState(np.zeros(2), np.zeros(2), rows + 50)  # long after convergence
    nxt = kalman_step(params, state, np.full(2, 1e-3))
    assert np.allclose(nxt.pos, params.gain0[-1] * 1e-3)
    assert nxt.step == rows + 51
    assert np.allclose(covariance(params, state), params.cov[-1])


def test_filter_velocity_is_far_better_than_differencing_counts() -> None:
    """3.1.2: differencing counts at 500 Hz resolves 0.767 rad/s; the filter does much better."""
    params = KalmanParams(DT, np.full(3, MOTOR_QUANTUM), np.full(3, 10.0))
    t = np.arange(0, 4.0, DT)
    pos, vel = trajectory(t)
    z = quantise(pos, params.quantum)
    state = initial_state(params, z[0])
    est = []
    for zk in z[1:]:
        state = kalman_step(params, state, zk)
        est.append(state.vel)
    settled = slice(500, None)
    err_kf = np.sqrt(np.mean((np.array(est)[settled] - vel[1:][settled]) ** 2))
    err_diff = np.sqrt(np.mean((np.diff(z, axis=0)[settled] / DT - vel[1:][settled]) ** 2))
    assert err_diff > 0.25
    assert err_kf < err_diff / 2.5


def test_bad_parameters_raise() -> None:
    with pytest.raises(ConfigError):
        KalmanParams(0.0, np.ones(2), np.ones(2))
    with pytest.raises(ConfigError):
        KalmanParams(DT, np.array([1.0, -1.0]), np.ones(2))
    with pytest.raises(ConfigError):
        initial_state(KalmanParams(DT, np.ones(2), np.ones(2)), np.zeros(3))
