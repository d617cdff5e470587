"""Rotations and homogeneous transforms: skew matrices (2.12)/(2.25), the rotation error of
B.1 (2.24), roll-pitch-yaw poses (A.13) and their rates, averaging of poses.

All angles in rad, lengths in m. Roll-pitch-yaw follows (A.13): ``R = Rz(yaw) Ry(pitch)
Rx(roll)`` with ``rpy = (roll, pitch, yaw)`` (the thesis calls them γ, β, α).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


def skew(p: npt.ArrayLike) -> Matrix:
    """The matrix P with ``P f = p × f`` ((2.12), (2.25)), (3, 3)."""
    return np.asarray(pin.skew(np.asarray(p, dtype=np.float64)))


def cross(a: Vector, b: Vector) -> Vector:
    """a × b for 3-vectors (np.cross costs ~10 µs per call; this ~1 µs)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def transform(rotation: npt.ArrayLike, translation: npt.ArrayLike) -> Matrix:
    """The (4, 4) homogeneous matrix [R p; 0 1] (2.21)."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def inverse(t: npt.ArrayLike) -> Matrix:
    """^B_A T from ^A_B T, using R⁻¹ = Rᵀ."""
    m = np.asarray(t, dtype=np.float64)
    r = m[:3, :3].T
    return transform(r, -r @ m[:3, 3])


def rotation_error(r_des: npt.ArrayLike, r_act: npt.ArrayLike) -> Vector:
    """The rotation error ∂ of (2.24)/(B.8), rad, (3,), in the axes both rotations are given in.

    ``∂ = ½ (n_a × n_d + o_a × o_d + a_a × a_d)``, the vector part of the skew-symmetric half of
    ``R_Δ = R_des R_actᵀ`` (2.23): for a rotation by θ about a unit axis u taking the actual
    orientation to the desired one it is ``sin(θ) u`` — the rotation vector for small errors.
    (B.1) misprints the third rows of both matrices (o_y, a_y for o_z, a_z); the derivation
    (B.4)-(B.8) is right.
    """
    d = (np.asarray(r_des, dtype=np.float64) @ np.asarray(r_act, dtype=np.float64).T).ravel().tolist()
    return np.array([0.5 * (d[7] - d[5]), 0.5 * (d[2] - d[6]), 0.5 * (d[3] - d[1])])


def rpy_matrix(rpy: npt.ArrayLike) -> Matrix:
    """(A.13): R = Rz(yaw) Ry(pitch) Rx(roll) for ``rpy = (roll, pitch, yaw)``, (3, 3)."""
    roll, pitch, yaw = (float(x) for x in np.asarray(rpy, dtype=np.float64))
    return np.asarray(pin.rpy.rpyToMatrix(roll, pitch, yaw))


def matrix_rpy(r: npt.ArrayLike) -> Vector:
    """Inverse of :func:`rpy_matrix`, pitch in [-π/2, π/2], (3,)."""
    return np.asarray(pin.rpy.matrixToRpy(np.asarray(r, dtype=np.float64)))


def rpy_rate_matrix(rpy: npt.ArrayLike) -> Matrix:
    """E with ``ω = E (d/dt) rpy`` (angular velocity in the fixed frame), (3, 3).

    ω = yaw' z + pitch' Rz(yaw) y + roll' Rz(yaw) Ry(pitch) x.
    """
    _, pitch, yaw = np.asarray(rpy, dtype=np.float64)
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])


def rpy_angular_velocity_acceleration(
    rpy: npt.ArrayLike, rpy_d: npt.ArrayLike, rpy_dd: npt.ArrayLike
) -> tuple[Vector, Vector]:
    """Angular velocity and acceleration (fixed frame, rad/s and rad/s²) of an RPY path."""
    _, pitch, yaw = np.asarray(rpy, dtype=np.float64)
    rd, pd, yd = np.asarray(rpy_d, dtype=np.float64)
    e = rpy_rate_matrix(rpy)
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    e2_dot = yd * np.array([-cy, -sy, 0.0])
    e3_dot = yd * np.array([-sy * cp, cy * cp, 0.0]) + pd * np.array([-cy * sp, -sy * sp, -cp])
    omega = e @ np.asarray(rpy_d, dtype=np.float64)
    alpha = e @ np.asarray(rpy_dd, dtype=np.float64) + pd * e2_dot + rd * e3_dot
    return omega, alpha


def rpy_rates_to_angular(rpy: list[float], rpy_d: list[float], rpy_dd: list[float]
                         ) -> tuple[list[float], list[float]]:
    """:func:`rpy_angular_velocity_acceleration` on plain floats (the 2 ms path's version)."""
    _, pitch, yaw = rpy
    rd, pd, yd = rpy_d
    rdd, pdd, ydd = rpy_dd
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    e3 = (cy * cp, sy * cp, -sp)  # Rz(yaw) Ry(pitch) x; e2 = Rz(yaw) y = (-sy, cy, 0); e1 = z
    omega = [rd * e3[0] - pd * sy, rd * e3[1] + pd * cy, rd * e3[2] + yd]
    alpha = [
        rdd * e3[0] - pdd * sy - pd * yd * cy + rd * (-yd * sy * cp - pd * cy * sp),
        rdd * e3[1] + pdd * cy - pd * yd * sy + rd * (yd * cy * cp - pd * sy * sp),
        rdd * e3[2] + ydd - rd * pd * cp,
    ]
    return omega, alpha


def average_rotation(rotations: list[Matrix], weights: list[float]) -> Matrix:
    """Weighted geodesic (Karcher) mean of rotations, (3, 3); weights need not be normalised.

    Two Gauss-Newton steps from the heaviest rotation; exact for two rotations less than π apart.
    """
    w = np.asarray(weights, dtype=np.float64)
    if len(rotations) != len(w) or not rotations or np.any(w < 0) or w.sum() <= 0:
        raise ControlError("average_rotation needs as many non-negative weights as rotations")
    w = w / w.sum()
    mean = rotations[int(np.argmax(w))]
    for _ in range(2):
        step = sum(wi * pin.log3(mean.T @ ri) for wi, ri in zip(w, rotations, strict=True))
        mean = mean @ pin.exp3(np.asarray(step))
    return np.asarray(mean)
