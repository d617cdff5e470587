"""Stiffness laws per Cartesian axis: the time-varying (saturating) stiffness (2.27)/(2.28) and
the constant stiffness it is compared with (4.2.1).

Axes are the six of the object error E = [d; ∂] (m, rad); forces are N on the translational axes
and N·m on the rotational ones. Every law restores: the force has the sign of E (see
``controller`` conventions), so it pushes the object towards its desired pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]


def _vec6(name: str, v: npt.ArrayLike, *, positive: bool) -> Vector:
    a = np.array(v, dtype=np.float64)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be 6 finite numbers", key=name, value=v,
                          expected="[x, y, z, rx, ry, rz]")
    if positive and not np.all(a > 0):
        raise ConfigError(f"{name} must be > 0 on every axis", key=name, value=v, expected="> 0")
    if not positive and not np.all(a >= 0):
        raise ConfigError(f"{name} must be >= 0 on every axis", key=name, value=v, expected=">= 0")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class TimeVaryingStiffness:
    """(2.27): ``F = sign(e) Fmax (1 - exp(-|e|/ξ))`` per axis.

    fmax: the force each axis saturates at, N / N·m. xi: rise constants, m / rad. The stiffness
    near zero error is ``K0 = Fmax/ξ`` (2.28); at ``e = ξ`` the force is (1 - 1/e) Fmax ≈ 0.63 Fmax.
    """

    fmax: Vector
    xi: Vector
    _neg_inv_xi: Vector = field(init=False, repr=False)
    _k0: Vector = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fmax", _vec6("fmax", self.fmax, positive=False))
        object.__setattr__(self, "xi", _vec6("xi", self.xi, positive=True))
        neg_inv = -1.0 / self.xi
        neg_inv.flags.writeable = False
        object.__setattr__(self, "_neg_inv_xi", neg_inv)
        k0 = self.fmax / self.xi  # (2.28), the numbers of k0, once (tangent is per cycle)
        k0.flags.writeable = False
        object.__setattr__(self, "_k0", k0)

    @property
    def k0(self) -> Vector:
        """(2.28): stiffness at zero error, N/m and N·m/rad."""
        return np.asarray(self.fmax / self.xi)

    def force(self, e: Vector) -> Vector:
        """Stiffness force for error e (2.27), same sign as e, |F| < Fmax."""
        mag = -np.expm1(np.abs(e) * self._neg_inv_xi)
        return np.asarray(np.copysign(mag * self.fmax, e))

    def secant(self, e: Vector, force: Vector) -> Vector:
        """K(t) = F/e per axis (the stiffness the law applies at this error), K0 at e = 0."""
        k = self.k0
        nz = e != 0.0
        np.divide(force, e, out=k, where=nz)
        return k

    def tangent(self, e: Vector) -> Vector:
        """dF/de = K0 exp(-|e|/ξ): the incremental stiffness at error e."""
        return np.asarray(self._k0 * np.exp(np.abs(e) * self._neg_inv_xi))


@dataclass(frozen=True, eq=False)
class ConstantStiffness:
    """The conventional law: ``F = K_p e`` per axis (kp in N/m and N·m/rad)."""

    kp: Vector

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _vec6("kp", self.kp, positive=False))

    @property
    def k0(self) -> Vector:
        """The (constant) stiffness, N/m and N·m/rad."""
        return np.array(self.kp)

    def force(self, e: Vector) -> Vector:
        """Stiffness force K_p e."""
        return np.asarray(self.kp * e)

    def secant(self, e: Vector, force: Vector) -> Vector:
        """K(t) = K_p (independent of the error)."""
        del e, force
        return np.array(self.kp)

    def tangent(self, e: Vector) -> Vector:
        """dF/de = K_p."""
        del e
        return np.array(self.kp)


StiffnessLaw = TimeVaryingStiffness | ConstantStiffness


def constant_equivalent(law: TimeVaryingStiffness) -> ConstantStiffness:
    """The constant law with the time-varying law's stiffness at the origin (4.2.1)."""
    return ConstantStiffness(law.k0)
