"""The carried object's rigid-body model: M_0 (2.5) and B_0 (2.6), in station-frame axes, and
the pipe inertia estimates of 4.2 (4.6)/(4.7)/(4.11).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from controller.frames import cross
from wamcell import wam_data
from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ObjectParams:
    """Mass (kg) and inertia tensor about the object origin in object axes (kg·m²).

    The object frame's origin is taken as the centre of mass (the thesis's objects are symmetric
    about it). gravity: magnitude, m/s², acting along -z of the station frame.
    """

    mass: float
    inertia: Matrix
    gravity: float = wam_data.GRAVITY
    weight: Vector = field(init=False, repr=False)

    def __post_init__(self) -> None:
        inertia = np.array(self.inertia, dtype=np.float64)
        if not self.mass >= 0 or inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T):
            raise ConfigError("object needs mass >= 0 and a symmetric (3, 3) inertia",
                              key="object", value=(self.mass, self.inertia),
                              expected="mass kg, inertia kg·m² (3, 3)")
        if np.any(np.linalg.eigvalsh(inertia) < 0):
            raise ConfigError("object inertia must be positive semi-definite", key="object.inertia",
                              value=self.inertia, expected="eigenvalues >= 0")
        inertia.flags.writeable = False
        object.__setattr__(self, "inertia", inertia)
        # -m g with g = [0, 0, -gravity]: the linear part of B_0 (2.6)
        w = np.array([0.0, 0.0, self.mass * self.gravity])
        w.flags.writeable = False
        object.__setattr__(self, "weight", w)


def inertia_in_station(obj: ObjectParams, r_station_object: Matrix) -> Matrix:
    """The object's inertia in station axes, R I Rᵀ, kg·m²."""
    return np.asarray(r_station_object @ obj.inertia @ r_station_object.T)


def mass_matrix(obj: ObjectParams, r_station_object: Matrix) -> Matrix:
    """(2.5): M_0 = diag(m I, I_S), (6, 6)."""
    m0 = np.zeros((6, 6))
    m0[:3, :3] = obj.mass * np.eye(3)
    m0[3:, 3:] = inertia_in_station(obj, r_station_object)
    return m0


def body_forces(obj: ObjectParams, inertia_s: Matrix, omega: Vector) -> Vector:
    """(2.6): B_0 = [-m g; ω × I ω] in station axes (N, N·m), (6,).

    inertia_s: the inertia in station axes; omega: object angular velocity, rad/s.
    """
    return np.concatenate([obj.weight, cross(omega, inertia_s @ omega)])


def pipe_inertia(mass: float, inner_d: float, outer_d: float, length: float,
                 axis: int = 0) -> Matrix:
    """Inertia of a thick-walled pipe about its centre, kg·m², its symmetry axis along ``axis``.

    Axial: m (ID² + OD²)/8; transverse: m ((ID² + OD²)/16 + L²/12). (4.6) prints ½ m (ID² +
    OD²), i.e. diameters where the formula has radii, 4 times too large: (4.11)'s 0.00433 kg·m²
    for the 1.28 kg pipe of experiment 2 is exactly that, the correct value is 0.00108 kg·m².
    (4.11)'s transverse 0.16401 kg·m² is the slender-rod term alone (0.16455 with the wall).
    """
    axial = mass * (inner_d**2 + outer_d**2) / 8.0
    transverse = mass * ((inner_d**2 + outer_d**2) / 16.0 + length**2 / 12.0)
    diag = [transverse] * 3
    diag[axis] = axial
    return np.diag(diag)


def rod_with_end_masses_inertia(rod_mass: float, rod_length: float, end_mass: float,
                                span: float) -> float:
    """(4.7): transverse inertia of a rod plus two point masses ``span`` apart, kg·m²."""
    return rod_mass * rod_length**2 / 12.0 + 2.0 * end_mass * (span / 2.0) ** 2
