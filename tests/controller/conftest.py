"""Fixtures of the controller tests: models are built once per module (they are immutable)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from controller.model import WamModel, wam7
from wamcell import wam_data


@pytest.fixture(scope="module")
def wam() -> WamModel:
    return wam7(hand=True)


@pytest.fixture(scope="module")
def rng() -> np.random.Generator:
    return np.random.default_rng(20100501)


@pytest.fixture()
def random_q(rng: np.random.Generator) -> Callable[[], np.ndarray]:
    """A maker of joint configurations inside Table C.1's limits."""
    lo = np.array([lim.lower for lim in wam_data.JOINT_LIMITS])
    hi = np.array([lim.upper for lim in wam_data.JOINT_LIMITS])
    return lambda: lo + (hi - lo) * rng.random(7)
