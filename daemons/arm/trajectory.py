"""The desired object pose of each task state (A.2, A.3).

* APPROACH: the grasp-state path, a Cartesian line from the object pose this arm computes at
  its home position to the cooperative path's start, rest-to-rest quintic over ``approach_s``
  ("the trajectory refers to an object position to avoid changing the controller", A.3);
* WAIT_TRIGGER: the path's start; COOPERATIVE: the path at the time since the trigger (the
  "triggered ramp"); HOLD: its end.

Each segment is a straight line in position and in roll-pitch-yaw (A.13) with the rest-to-rest
quintic s(u) = 10u³ - 15u⁴ + 6u⁵ (u = t/T in [0, 1]): the correct coefficients for zero
velocity and acceleration at both ends (A.10-A.12 as printed are not, see controller).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daemons.arm.task import TaskStatus
from daemons.scenario import Pose, Scenario
from daemons.states import State

Vector = np.ndarray


def quintic(u: float) -> tuple[float, float]:
    """s(u) and ds/du of the rest-to-rest quintic, u clipped to [0, 1]."""
    u = min(1.0, max(0.0, u))
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4


def rpy_matrix(rpy: Vector) -> Vector:
    """R = Rz(yaw) Ry(pitch) Rx(roll), (A.13)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_rpy(r: Vector) -> Vector:
    """The inverse of :func:`rpy_matrix` (pitch in [-π/2, π/2])."""
    pitch = np.arcsin(-np.clip(r[2, 0], -1.0, 1.0))
    return np.array([np.arctan2(r[2, 1], r[2, 2]), pitch, np.arctan2(r[1, 0], r[0, 0])])


def _rpy_rate_to_omega(rpy: Vector, rate: Vector) -> Vector:
    """Angular velocity in {S} of R(rpy(t)) for rpy rates ``rate``."""
    _, p, y = rpy
    ez = np.array([0.0, 0.0, 1.0])
    ey = np.array([-np.sin(y), np.cos(y), 0.0])
    ex = np.array([np.cos(y) * np.cos(p), np.sin(y) * np.cos(p), -np.sin(p)])
    return np.asarray(rate[2] * ez + rate[1] * ey + rate[0] * ex)


@dataclass(frozen=True)
class DesiredPose:
    vector: Vector  #: (6,) position, m, and rpy, rad
    twist: Vector   #: (6,) linear, m/s, and angular velocity in {S}, rad/s

    @property
    def pose(self) -> Vector:
        out = np.eye(4)
        out[:3, :3] = rpy_matrix(self.vector[3:])
        out[:3, 3] = self.vector[:3]
        return out

    def frozen(self) -> DesiredPose:
        """The same pose at rest (a hold)."""
        return DesiredPose(self.vector, np.zeros(6))


def _line(a: Vector, b: Vector, t: float, duration: float) -> DesiredPose:
    s, ds = quintic(t / duration)
    v = a + s * (b - a)
    rate = (b - a) * ds / duration
    return DesiredPose(v, np.concatenate((rate[:3], _rpy_rate_to_omega(v[3:], rate[3:]))))


def _vec(p: Pose) -> Vector:
    return np.array([*p.position, *p.rpy])


def along_path(scenario: Scenario, tau: float) -> DesiredPose:
    """The cooperative path at ``tau`` s after the trigger (segments, then their pauses)."""
    path = scenario.path
    a = _vec(path.start)
    for seg in path.segments:
        b = _vec(seg.goal)
        if tau < seg.move_s:
            return _line(a, b, tau, seg.move_s)
        tau -= seg.move_s + seg.pause_s
        a = b
        if tau < 0:
            break
    return DesiredPose(a, np.zeros(6))


def desired_pose(scenario: Scenario, status: TaskStatus, t: float, home_object: Vector) -> DesiredPose:
    """The desired object pose in {S} for this cycle (``home_object`` is a (4, 4) pose)."""
    s = status.state
    start = _vec(scenario.path.start)
    if s == State.APPROACH:
        home = np.concatenate((home_object[:3, 3], matrix_rpy(home_object[:3, :3])))
        # unwrap so the line turns the short way round
        home[3:] = start[3:] + (home[3:] - start[3:] + np.pi) % (2 * np.pi) - np.pi
        return _line(home, start, status.elapsed(t), scenario.timeline.approach_s)
    if s in (State.COOPERATIVE, State.HOLD):
        return along_path(scenario, status.path_time(t))
    return DesiredPose(start, np.zeros(6))
