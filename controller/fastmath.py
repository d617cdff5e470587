"""Small dense linear algebra with little per-call overhead, for the 2 ms control path.

``numpy.linalg.solve`` spends ~3 µs of its ~4 µs on a 6×6 system in Python-level checks and an
``errstate`` context; the gufunc it wraps takes under 1 µs. :func:`solve` calls that gufunc when
this numpy has it (checked once at import on a known system) and falls back to the public
function otherwise. A singular system yields non-finite values (numpy warns "invalid value"),
which :func:`solve` turns into :class:`~wamcell.errors.ControlError`. :func:`eigh` is
``numpy.linalg.eigh`` the same way (the same LAPACK call on the same data: bit for bit), as is
:func:`svd` ``numpy.linalg.svd(a, full_matrices=False)``, and :func:`einsum` ``numpy.einsum``
and :func:`clip` ``numpy.clip`` without their Python wrappers (the same C functions).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


def _pick_solver(name: str, b: npt.NDArray[np.float64]) -> Callable[[Matrix, Vector], Vector]:
    try:
        from numpy.linalg import _umath_linalg  # the gufuncs behind numpy.linalg

        fast: Callable[[Matrix, Vector], Vector] = getattr(_umath_linalg, name)
        a = np.array([[4.0, 1.0], [1.0, 3.0]])
        if np.allclose(fast(a, b), np.linalg.solve(a, b)):
            return fast
    except (ImportError, AttributeError, TypeError, ValueError):  # pragma: no cover - other numpy
        pass
    return _public_solve  # pragma: no cover - other numpy


def _public_solve(a: Matrix, b: Vector) -> Vector:  # pragma: no cover - other numpy
    try:
        return np.asarray(np.linalg.solve(a, b))
    except np.linalg.LinAlgError:
        return np.full(np.shape(b), np.nan)


#: ``ndarray.sum()`` without its Python wrapper: ``_methods._sum`` hands the array to this very
#: reduction, so ``_add_reduce(x, None)`` (all axes, numpy's pairwise order) is the same number
_add_reduce = np.add.reduce

_SOLVE_VECTOR = _pick_solver("solve1", np.array([1.0, 2.0]))
_SOLVE_MATRIX = _pick_solver("solve", np.array([[1.0, 0.0], [2.0, 1.0]]))


def solve(a: Matrix, b: Vector) -> Vector:
    """x with a x = b for a square float64 matrix a and a vector or matrix b; ControlError if
    a is singular."""
    x = _SOLVE_VECTOR(a, b) if b.ndim == 1 else _SOLVE_MATRIX(a, b)
    if not math.isfinite(float(_add_reduce(x, None))):
        raise ControlError("singular linear system in the control law")
    return x


def _pick_eigh() -> Callable[[Matrix], tuple[Vector, Matrix]] | None:
    try:
        from numpy.linalg import _umath_linalg

        fast = _umath_linalg.eigh_lo  # what numpy.linalg.eigh(a) (UPLO="L") calls
        a = np.array([[4.0, 1.0], [1.0, 3.0]])
        w, v = fast(a, signature="d->dd")
        w0, v0 = np.linalg.eigh(a)
        if np.array_equal(w, w0) and np.array_equal(v, v0):
            return lambda m: fast(m, signature="d->dd")
    except (ImportError, AttributeError, TypeError, ValueError):  # pragma: no cover - other numpy
        pass
    return None  # pragma: no cover - other numpy


_EIGH = _pick_eigh()


def eigh(a: Matrix) -> tuple[Vector, Matrix]:
    """``numpy.linalg.eigh(a)`` of a symmetric float64 matrix (eigenvalues ascending, vectors
    as columns): the same numbers; LinAlgError from numpy where it does not converge."""
    if _EIGH is not None:
        w, v = _EIGH(a)
        if math.isfinite(float(_add_reduce(w, None))):
            return w, v
    w, v = np.linalg.eigh(a)  # the public function: raises where LAPACK did not converge
    return np.asarray(w), np.asarray(v)


def _pick_svd() -> Callable[[Matrix], tuple[Matrix, Vector, Matrix]] | None:
    try:
        from numpy.linalg import _umath_linalg

        fast = _umath_linalg.svd_s  # what numpy.linalg.svd(a, full_matrices=False) calls
        a = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 2.0]])
        u, s, vt = fast(a, signature="d->ddd")
        u0, s0, vt0 = np.linalg.svd(a, full_matrices=False)
        if np.array_equal(u, u0) and np.array_equal(s, s0) and np.array_equal(vt, vt0):
            return lambda m: fast(m, signature="d->ddd")
    except (ImportError, AttributeError, TypeError, ValueError):  # pragma: no cover - other numpy
        pass
    return None  # pragma: no cover - other numpy


_SVD = _pick_svd()


def svd(a: Matrix) -> tuple[Matrix, Vector, Matrix]:
    """``numpy.linalg.svd(a, full_matrices=False)`` of a real 2-D float64 matrix: (u, s, vt),
    the same numbers. Where the SVD does not converge the gufunc gives non-finite values
    (numpy warns "invalid value") where the public function raises LinAlgError: check
    ``s`` (or call the public function) where that matters."""
    if _SVD is not None:
        return _SVD(a)
    u, s, vt = np.linalg.svd(a, full_matrices=False)  # pragma: no cover - other numpy
    return np.asarray(u), np.asarray(s), np.asarray(vt)  # pragma: no cover - other numpy


def _pick_einsum() -> Callable[..., Vector]:
    """``np.einsum`` without its Python wrapper: with ``optimize`` off (its default) the
    wrapper only hands the operands to this C function, so the numbers are the same."""
    try:
        from numpy._core._multiarray_umath import (  # type: ignore[import-not-found]
            c_einsum as fast,
        )

        c_einsum: Callable[..., Vector] = fast
        a = np.arange(6.0).reshape(2, 3)
        if np.array_equal(c_einsum("ij,ij->i", a, a), np.einsum("ij,ij->i", a, a)):
            return c_einsum
    except (ImportError, AttributeError):  # pragma: no cover - another numpy
        pass
    return np.einsum  # pragma: no cover - another numpy


#: ``numpy.einsum(subscripts, *operands)`` (no ``optimize``): the same numbers, ~1 µs less a call
einsum: Callable[..., Vector] = _pick_einsum()


def _pick_clip() -> Callable[..., Vector]:
    """``np.clip`` without its Python wrappers: for arrays it hands ``(a, lo, hi)`` through
    ``ndarray.clip`` to this ufunc, so the numbers are the same (NaNs and signed zeros too)."""
    try:
        from numpy._core.umath import clip as fast  # type: ignore[attr-defined]

        a = np.array([1.0, -5.0, 0.0, -0.0, np.nan, 7.0])
        lim = np.array([2.0, 2.0, 0.0, 0.0, 1.0, 3.0])
        if np.clip(a, -lim, lim).tobytes() == fast(a, -lim, lim).tobytes():
            ufunc: Callable[..., Vector] = fast
            return ufunc
    except (ImportError, AttributeError):  # pragma: no cover - another numpy
        pass
    return np.clip  # pragma: no cover - another numpy


#: ``numpy.clip(a, lo, hi)`` of float64 arrays: the same numbers, a few µs less a call
clip: Callable[..., Vector] = _pick_clip()
