"""controller.friction: (5.1) and its identification from constant-velocity runs."""

from __future__ import annotations

import numpy as np
import pytest

from controller.friction import (
    FrictionModel,
    constant_velocity_mask,
    identify_friction,
    identify_from_runs,
)
from controller.model import WamModel
from wamcell.errors import ConfigError


def test_friction_opposes_nothing_but_follows_the_velocity() -> None:
    exact = FrictionModel(np.array([1.0, 2.0]), np.array([0.5, 0.1]), v_smooth=0.0)
    assert np.allclose(exact.torque(np.array([2.0, -1.0])), [2.0, -2.1])
    smooth = FrictionModel(np.array([1.0, 2.0]), np.array([0.5, 0.1]))
    assert np.allclose(smooth.torque(np.zeros(2)), 0.0)  # no chattering at rest
    assert np.allclose(smooth.torque(np.array([1.0, -1.0])), exact.torque(np.array([1.0, -1.0])))


def test_identification_recovers_coulomb_and_viscous(rng: np.random.Generator) -> None:
    fc, fv = np.array([1.5, 0.8, 0.3]), np.array([0.9, 0.4, 0.05])
    speeds = np.repeat([-1.0, -0.5, -0.2, 0.2, 0.5, 1.0], 200)
    qd = np.stack([speeds, 0.7 * speeds, 2.0 * speeds], axis=1) + rng.normal(0, 0.01, (1200, 3))
    tau_model = rng.normal(0, 5.0, (1200, 3))  # gravity etc. at each sample
    tau_meas = tau_model + fc * np.sign(qd) + fv * qd + rng.normal(0, 0.02, (1200, 3))
    model = identify_friction(qd, tau_meas, tau_model)
    assert np.allclose(model.coulomb, fc, atol=0.01)
    assert np.allclose(model.viscous, fv, atol=0.02)


def test_identification_masks_and_validates() -> None:
    qd = np.array([[0.5], [0.6], [-0.5], [-0.6], [0.01]])
    tau = np.array([[1.5], [1.6], [-1.5], [-1.6], [100.0]])
    model = identify_friction(qd, tau, np.zeros_like(tau))  # the slow sample is ignored
    assert model.coulomb[0] == pytest.approx(1.0) and model.viscous[0] == pytest.approx(1.0)
    mask = constant_velocity_mask(np.array([[0.0], [0.0], [0.0], [0.0], [3.0]]))
    assert mask[:, 0].tolist() == [True, True, True, True, False]
    with pytest.raises(ConfigError):
        identify_friction(qd[:2], tau[:2], np.zeros((2, 1)))  # one direction only
    with pytest.raises(ConfigError):
        identify_friction(qd, tau, np.zeros((4, 1)))
    with pytest.raises(ConfigError):
        identify_friction(qd, tau, np.zeros_like(tau), mask=np.ones((2, 2)))


def test_identification_from_logged_constant_velocity_runs(wam: WamModel) -> None:
    """Chapter 5: move the joints at several constant speeds, subtract the model, fit (5.1)."""
    fc, fv = np.linspace(0.4, 1.6, 7), np.linspace(0.05, 0.5, 7)
    truth = FrictionModel(fc, fv, v_smooth=0.0)
    t_parts, q_parts, qd_parts = [], [], []
    start, q = 0.0, np.zeros(7)
    for speed in (0.3, -0.3, 0.6, -0.6):
        t = start + np.arange(0, 1.0, 0.01)
        qd = np.full((t.size, 7), speed)
        t_parts.append(t)
        q_parts.append(q + (t - start)[:, None] * speed)
        qd_parts.append(qd)
        start, q = t[-1] + 0.5, q_parts[-1][-1]  # the change of speed happens between runs
    t, q, qd = np.concatenate(t_parts), np.concatenate(q_parts), np.concatenate(qd_parts)
    tau = np.array([wam.rnea(a, b, np.zeros(7)) for a, b in zip(q, qd, strict=True)]) + truth.torque(qd)
    model = identify_from_runs(wam, t, q, qd, tau)
    assert np.allclose(model.coulomb, fc, atol=1e-6)
    assert np.allclose(model.viscous, fv, atol=1e-6)
    with pytest.raises(ConfigError):
        identify_from_runs(wam, t[::-1], q, qd, tau)
