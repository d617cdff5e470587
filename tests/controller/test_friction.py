"""controller.friction: (5.1) and its identification from constant-velocity runs."""

from __future__ import annotations

import numpy as np
import pytest

from controller.friction import FrictionModel, constant_velocity_mask, identify_friction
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
