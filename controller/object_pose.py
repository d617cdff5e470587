"""Where the object is: its pose and twist from one arm's kinematic chain (2.19), and a
consensus estimate from both arms' chains (the thesis's chapter 5 asks for one).

Each arm's chain gives ^S_O T = ^S_B T ^B_T T ^T_O T (2.19). With imperfect joint zeros the
two chains disagree (Figure 4.11: millimetres to centimetres); each arm then pushes towards
its own idea of the error and the difference ends up as internal force. The consensus
estimate is the weighted mean of the chains' estimates (positions and twists linearly,
orientations on the rotation group), so both arms act on the same error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from controller import frames
from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ObjectEstimate:
    """One estimate of the object's state: what an arm shares with its peer each cycle.

    pose: ^S_O T, (4, 4). twist: [v; ω] of the object origin in station axes (m/s, rad/s), (6,).
    """

    pose: Matrix
    twist: Vector


def object_pose(t_station_base: Matrix, t_base_tool: Matrix, t_tool_object: Matrix) -> Matrix:
    """(2.19): ^S_O T = ^S_B T ^B_T T ^T_O T, (4, 4)."""
    return np.asarray(t_station_base @ t_base_tool @ t_tool_object)


def object_twist(tool_twist: Vector, p_tool: Vector, p_object: Vector) -> Vector:
    """Twist of the object origin from the tool's twist (all station axes), rigid grasp.

    ω_O = ω_T, v_O = v_T + ω_T × (p_O - p_T).
    """
    v, w = tool_twist[:3], tool_twist[3:]
    return np.concatenate([v + frames.cross(w, p_object - p_tool), w])


def consensus(estimates: Sequence[ObjectEstimate], weights: Sequence[float] | None = None
              ) -> ObjectEstimate:
    """The weighted mean of several estimates (equal weights by default)."""
    if not estimates:
        raise ControlError("consensus needs at least one estimate")
    w = np.ones(len(estimates)) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (len(estimates),) or np.any(w < 0) or not w.sum() > 0:
        raise ControlError("consensus weights must be non-negative, one per estimate")
    w = w / w.sum()
    p = sum(wi * e.pose[:3, 3] for wi, e in zip(w, estimates, strict=True))
    r = frames.average_rotation([e.pose[:3, :3] for e in estimates], list(w))
    twist = sum(wi * e.twist for wi, e in zip(w, estimates, strict=True))
    return ObjectEstimate(frames.transform(r, np.asarray(p)), np.asarray(twist))


@dataclass(frozen=True, eq=False)
class ObjectTarget:
    """The desired object motion at one instant, station frame.

    pose: ^S_O T desired, (4, 4). twist: [v; ω] desired (m/s, rad/s). accel: [a; α] desired
    (m/s², rad/s²), the feed-forward Ẍ_des of the law.
    """

    pose: Matrix
    twist: Vector
    accel: Vector

    @classmethod
    def at_rest(cls, pose: npt.ArrayLike) -> ObjectTarget:
        """Hold ``pose`` still."""
        return cls(np.array(pose, dtype=np.float64), np.zeros(6), np.zeros(6))
