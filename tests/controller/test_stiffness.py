"""controller.stiffness: invariants of (2.27)/(2.28) and the thesis's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller import presets
from controller.stiffness import ConstantStiffness, TimeVaryingStiffness, constant_equivalent
from wamcell.errors import ConfigError

LAWS = [presets.EXPERIMENT_1_STIFFNESS, presets.EXPERIMENT_2_STIFFNESS]
errors6 = st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=6, max_size=6).map(np.array)


@pytest.mark.parametrize("law", LAWS)
def test_zero_error_gives_zero_force(law: TimeVaryingStiffness) -> None:
    assert np.all(law.force(np.zeros(6)) == 0.0)


@given(errors6)
def test_force_restores_and_is_bounded_by_fmax(e: np.ndarray) -> None:
    for law in LAWS:
        f = law.force(e)
        assert np.all(np.abs(f) <= law.fmax)
        assert np.all(f * e >= 0)  # same sign as E = X_des - X_act: towards the target
        assert np.all((f != 0) | (np.abs(e) < 1e-300))  # any error gets a force


@given(errors6)
def test_secant_stiffness_is_between_zero_and_k0(e: np.ndarray) -> None:
    law = presets.EXPERIMENT_1_STIFFNESS
    k = law.secant(e, law.force(e))
    assert np.all(k >= 0) and np.all(k <= law.k0 * (1 + 1e-12))


@pytest.mark.parametrize("law", LAWS)
def test_k_at_zero_is_fmax_over_xi(law: TimeVaryingStiffness) -> None:
    assert np.allclose(law.secant(np.zeros(6), np.zeros(6)), law.fmax / law.xi)
    assert np.allclose(law.tangent(np.zeros(6)), law.fmax / law.xi)
    tiny = np.full(6, 1e-9)
    assert np.allclose(law.force(tiny) / tiny, law.k0, rtol=1e-6)


def test_insertion_gains_give_1000_n_per_m() -> None:
    """4.2.1 / Figure 4.10: K0 = 20/0.02 = 30/0.03 = 1000 N/m."""
    assert np.allclose(presets.EXPERIMENT_1_STIFFNESS.k0[:3], 1000.0)
    assert np.allclose(presets.EXPERIMENT_1_STIFFNESS.k0[3:], 20.0)


def test_transport_gains_give_1_n_per_mm_and_30_nm_per_rad() -> None:
    """4.2.2: 1 N/mm and 30 N·m/rad when E << 1."""
    k0 = presets.EXPERIMENT_2_STIFFNESS.k0
    assert np.allclose(k0[:3], 1000.0)
    assert np.allclose(k0[3:], 30.0, rtol=3e-3)  # ξ printed to 3 digits


@pytest.mark.parametrize("law", LAWS)
def test_force_at_the_rise_constant_is_63_percent(law: TimeVaryingStiffness) -> None:
    f = law.force(law.xi)
    assert np.allclose(f / law.fmax, 1 - math.exp(-1))
    assert np.allclose(f / law.fmax, 0.63, atol=0.005)
    assert np.allclose(law.force(-law.xi), -f)


def test_constant_law_and_equivalent() -> None:
    law = ConstantStiffness(np.array([1000.0, 1000, 1000, 50, 50, 50]))
    e = np.array([0.01, -0.02, 0.0, 0.1, 0.0, -0.1])
    assert np.allclose(law.force(e), law.kp * e)
    assert np.allclose(law.secant(e, law.force(e)), law.kp)
    eq = constant_equivalent(presets.EXPERIMENT_1_STIFFNESS)
    assert np.allclose(eq.kp, [1000, 1000, 1000, 20, 20, 20])
    big = np.full(6, 0.5)  # far beyond ξ: the constant law exceeds Fmax, the varying one does not
    assert np.all(np.abs(eq.force(big)) > presets.EXPERIMENT_1_STIFFNESS.fmax)


def test_bad_gains_raise_config_error() -> None:
    with pytest.raises(ConfigError):
        TimeVaryingStiffness(np.ones(6), np.zeros(6))
    with pytest.raises(ConfigError):
        TimeVaryingStiffness(np.ones(5), np.ones(5))
    with pytest.raises(ConfigError):
        ConstantStiffness(-np.ones(6))
