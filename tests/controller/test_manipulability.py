"""controller.manipulability: (4.15) and the manipulability gradient."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controller.manipulability import conditioning, manipulability, manipulability_gradient
from controller.model import WamModel


def test_conditioning_4_15(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    j = wam.jacobian(random_q())
    c = conditioning(j)
    assert np.allclose(c.singular_values, np.linalg.svd(j, compute_uv=False))
    assert np.isclose(c.condition, c.singular_values[0] / c.singular_values[-1])
    assert np.isclose(c.manipulability, manipulability(j))
    vals, vecs = np.linalg.eigh(j @ j.T)
    c_j = vecs @ np.diag(np.sqrt(vals)) @ vecs.T
    assert np.allclose(c_j @ c_j, j @ j.T)
    assert np.allclose(c.axis, np.diag(c_j))


def test_singular_pose_has_infinite_condition(wam: WamModel) -> None:
    c = conditioning(wam.jacobian(np.zeros(7)))  # stretched straight up
    assert c.manipulability < 1e-9
    assert c.condition > 1e6


def test_manipulability_gradient_matches_finite_differences(
    wam: WamModel, random_q: Callable[[], np.ndarray]
) -> None:
    q = random_q()
    h = 1e-6
    num = np.array([(manipulability(wam.jacobian(q + h * e)) - manipulability(wam.jacobian(q - h * e)))
                    / (2 * h) for e in np.eye(7)])
    assert np.allclose(manipulability_gradient(wam.jacobian(q)), num, atol=1e-6)
