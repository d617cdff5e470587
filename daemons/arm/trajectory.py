"""The desired object motion of each task state (A.2, A.3), from ``controller.trajectory``.

* APPROACH: the grasp-state path, a Cartesian line from the object pose this arm computes at
  its starting posture to the cooperative path's start, rest-to-rest quintic over
  ``approach_s`` ("the trajectory refers to an object position to avoid changing the
  controller", A.3);
* WAIT_TRIGGER: the path's start; COOPERATIVE: the path at the time since the trigger (the
  "triggered ramp"); HOLD: its end; SAFE_HOLD and STOPPING: frozen where it was (the daemon).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controller import frames
from controller.object_pose import ObjectTarget
from controller.trajectory import CartesianTrajectory, PiecewiseQuintic, Waypoint
from daemons.arm.task import TaskStatus
from wamcell.scenario import Pose, Scenario
from wamcell.states import State

Vector = npt.NDArray[np.float64]


def _vec(p: Pose) -> Vector:
    return np.array([*p.position, *p.rpy])


@dataclass(frozen=True, eq=False)
class DesiredMotion:
    """One cycle's target and its [x y z roll pitch yaw] (for telemetry)."""

    target: ObjectTarget
    vector: Vector

    def frozen(self) -> DesiredMotion:
        """The same pose, at rest (a hold)."""
        return DesiredMotion(ObjectTarget.at_rest(self.target.pose), self.vector)


def cooperative_path(scenario: Scenario) -> CartesianTrajectory:
    """The scenario's object path (segments with pauses), t = 0 at the trigger."""
    path = scenario.path
    return CartesianTrajectory(PiecewiseQuintic.through(
        _vec(path.start), [Waypoint(_vec(s.goal), s.move_s, s.pause_s) for s in path.segments]))


def approach_path(scenario: Scenario, home_object: Vector) -> CartesianTrajectory:
    """From the object pose ``home_object`` ((4, 4), this arm's own chain at its starting
    posture) to the path's start in ``approach_s`` (rpy unwrapped to turn the short way)."""
    start = _vec(scenario.path.start)
    home = np.concatenate((home_object[:3, 3], frames.matrix_rpy(home_object[:3, :3])))
    home[3:] = start[3:] + (home[3:] - start[3:] + np.pi) % (2 * np.pi) - np.pi
    return CartesianTrajectory(PiecewiseQuintic.through(
        home, [Waypoint(start, scenario.timeline.approach_s)]))


class Schedule:
    """The desired motion for a task status (built once per arm)."""

    def __init__(self, scenario: Scenario, home_object: Vector) -> None:
        self.coop = cooperative_path(scenario)
        self.approach = approach_path(scenario, home_object)
        self.start = _vec(scenario.path.start)

    @staticmethod
    def _at(traj: CartesianTrajectory, t: float) -> DesiredMotion:
        target, p = traj.sample_and_position(t)  # one evaluation of the path, not two
        return DesiredMotion(target, p)

    def at(self, status: TaskStatus, t: float) -> DesiredMotion:
        s = status.state
        if s == State.APPROACH:
            return self._at(self.approach, status.elapsed(t))
        if s in (State.COOPERATIVE, State.HOLD):
            return self._at(self.coop, status.path_time(t))
        return self._at(self.coop, 0.0)
