"""controller.fastmath: the low-overhead solve equals numpy's and raises on singular systems."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from controller import fastmath
from wamcell.errors import ControlError


def test_solve_matches_numpy(rng: np.random.Generator) -> None:
    a = rng.normal(size=(6, 6))
    a = a @ a.T + np.eye(6)
    b = rng.normal(size=6)
    assert np.allclose(fastmath.solve(a, b), np.linalg.solve(a, b))


def test_singular_system_raises_control_error() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(ControlError):
            fastmath.solve(np.zeros((6, 6)), np.ones(6))
