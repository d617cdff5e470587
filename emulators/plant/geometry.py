"""Small geometric helpers for the plant (pure numpy, no pinocchio): rotations, segments.

Conventions: quaternions are pinocchio's free-flyer order (x, y, z, w); poses are (R, p) with
R the 3x3 rotation of the body frame in the world and p its origin, m.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from emulators.plant.config import Pose

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

AXES = {"x": 0, "y": 1, "z": 2}


def quat_to_matrix(qx: float, qy: float, qz: float, qw: float) -> Matrix:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return np.array([
        [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
        [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
        [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
    ])


def rot_z(angle: float) -> Matrix:
    """Rotation by ``angle`` (rad) about z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose_matrix(pose: Pose) -> Matrix:
    """The 4x4 homogeneous transform of a config :class:`Pose`."""
    t = np.eye(4)
    t[:3, :3] = np.array(pose.rotation, dtype=np.float64).reshape(3, 3)
    t[:3, 3] = pose.position
    return t


def skew(v: Vector) -> Matrix:
    """The cross-product matrix [v]x."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def axis_points(axis: str, length: float, center: float, n: int) -> Matrix:
    """``n`` points evenly along a body axis, (n, 3), in the body frame, m."""
    pts = np.zeros((n, 3))
    pts[:, AXES[axis]] = center + np.linspace(-length / 2, length / 2, n)
    return pts


def closest_points_segments(p1: Vector, q1: Vector, p2: Vector, q2: Vector
                            ) -> tuple[Vector, Vector]:
    """Closest points c1 on segment p1-q1 and c2 on segment p2-q2 (3-vectors).

    Clamped parametric solution; handles degenerate (point) and parallel segments.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    eps = 1e-12
    if a <= eps and e <= eps:
        return p1.copy(), p2.copy()
    if a <= eps:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = float(d1 @ r)
        if e <= eps:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = float(d1 @ d2)
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = min(max(-c / a, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    return p1 + s * d1, p2 + t * d2
