"""controller.object_model: M0 (2.5), B0 (2.6), the pipe inertias of 4.2."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller import object_model, presets
from controller.object_model import ObjectParams
from wamcell.errors import ConfigError


def test_mass_matrix_and_body_forces() -> None:
    obj = ObjectParams(2.0, np.diag([0.1, 0.2, 0.3]))
    r = pin.exp3(np.array([0.3, 0.2, -0.5]))
    m0 = object_model.mass_matrix(obj, r)
    assert np.allclose(m0[:3, :3], 2.0 * np.eye(3))
    assert np.allclose(m0[3:, 3:], r @ np.diag([0.1, 0.2, 0.3]) @ r.T)
    omega = np.array([0.5, -1.0, 2.0])
    b0 = object_model.body_forces(obj, m0[3:, 3:], omega)
    assert np.allclose(b0[:3], [0.0, 0.0, 2.0 * 9.81])  # -m g with g along -z: holds it up
    assert np.allclose(b0[3:], np.cross(omega, m0[3:, 3:] @ omega))


def test_experiment_1_weight_is_16_87_n() -> None:
    assert presets.EXPERIMENT_1_OBJECT.weight[2] == pytest.approx(16.87, abs=0.01)


def test_pipe_inertia_corrects_4_6() -> None:
    i = object_model.pipe_inertia(1.28, 0.0520, 0.0637, 1.24, axis=1)
    printed_axial = 0.5 * 1.28 * (0.0520**2 + 0.0637**2)
    assert printed_axial == pytest.approx(0.00433, abs=1e-5)  # (4.11) reproduces the slip
    assert i[1, 1] == pytest.approx(printed_axial / 4)
    assert i[0, 0] == pytest.approx(0.16401, abs=1e-3) and i[0, 0] == i[2, 2]


def test_rod_with_end_masses_4_7() -> None:
    assert object_model.rod_with_end_masses_inertia(1.0, 1.2, 0.5, 1.2) == pytest.approx(0.48)


def test_bad_object_raises() -> None:
    with pytest.raises(ConfigError):
        ObjectParams(-1.0, np.eye(3))
    with pytest.raises(ConfigError):
        ObjectParams(1.0, -np.eye(3))
