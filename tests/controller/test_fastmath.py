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


def test_svd_is_numpys_thin_svd() -> None:
    rng = np.random.default_rng(21)
    cases = [rng.normal(size=(6, 12)) for _ in range(200)] + [rng.normal(size=(12, 6)) for _ in range(50)]
    low = rng.normal(size=(6, 12))
    low[5] = low[4]
    cases += [low, np.zeros((6, 12)), np.eye(3)]
    for a in cases:
        got, want = fastmath.svd(a), np.linalg.svd(a, full_matrices=False)
        for x, y in zip(got, want, strict=True):
            assert x.shape == y.shape and x.tobytes() == y.tobytes()


def test_svd_of_nan_is_not_finite() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _, s, _ = fastmath.svd(np.full((3, 3), np.nan))
    assert not np.isfinite(s).all()


def test_clip_is_numpys() -> None:
    rng = np.random.default_rng(22)
    specials = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, -1e-300])
    for _ in range(500):
        t = rng.normal(scale=50.0, size=7)
        t[rng.integers(0, 7)] = rng.choice(specials)
        lim = np.abs(rng.normal(scale=30.0, size=7))
        lim[rng.integers(0, 7)] = rng.choice([0.0, np.inf])
        assert fastmath.clip(t, -lim, lim).tobytes() == np.clip(t, -lim, lim).tobytes()
