"""Small dense linear algebra with little per-call overhead, for the 2 ms control path.

``numpy.linalg.solve`` spends ~3 µs of its ~4 µs on a 6×6 system in Python-level checks and an
``errstate`` context; the gufunc it wraps takes under 1 µs. :func:`solve` calls that gufunc when
this numpy has it (checked once at import on a known system) and falls back to the public
function otherwise. A singular system yields non-finite values (numpy warns "invalid value"),
which :func:`solve` turns into :class:`~wamcell.errors.ControlError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


def _pick_solver() -> Callable[[Matrix, Vector], Vector]:
    try:
        from numpy.linalg import _umath_linalg  # the gufuncs behind numpy.linalg

        fast: Callable[[Matrix, Vector], Vector] = _umath_linalg.solve1
        a = np.array([[4.0, 1.0], [1.0, 3.0]])
        if np.allclose(fast(a, np.array([1.0, 2.0])), np.linalg.solve(a, np.array([1.0, 2.0]))):
            return fast
    except (ImportError, AttributeError, TypeError, ValueError):  # pragma: no cover - other numpy
        pass
    return _public_solve  # pragma: no cover - other numpy


def _public_solve(a: Matrix, b: Vector) -> Vector:  # pragma: no cover - other numpy
    try:
        return np.asarray(np.linalg.solve(a, b))
    except np.linalg.LinAlgError:
        return np.full(b.shape, np.nan)


_SOLVE = _pick_solver()


def solve(a: Matrix, b: Vector) -> Vector:
    """x with a x = b for a square float64 matrix a and vector b; ControlError if singular."""
    x = _SOLVE(a, b)
    if not math.isfinite(float(x.sum())):
        raise ControlError("singular linear system in the control law")
    return x
