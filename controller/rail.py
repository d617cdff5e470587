"""The arm on its rail (RTU): station/base transforms (3.3)/(3.4), the system Jacobian with the
rail column (2.31)/(2.32), the rail-boundary springs (C.2) and rail force to position (3.5).

The rail coordinate d (m) is the sled position from its home; it moves the base frame along its
own x axis. Left: ^S_B T = Tx(d - 2.3728). Right: ^S_B T = Rz(π) Tx(d - 2.3728), i.e. the base
at x_S = 2.3728 - d facing the other way (3.4). The station origin lies halfway between the two
homes, at the height of the bases.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wamcell import wam_data
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

#: (2.31): the rail's column of the Jacobian in the base frame (pure translation along x_B)
RAIL_COLUMN_BASE: Vector = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
RAIL_COLUMN_BASE.flags.writeable = False


class Side(enum.Enum):
    """Which of the two arms: left (base x along station x) or right (turned by π about z)."""

    LEFT = "left"
    RIGHT = "right"


def station_base_home(side: Side, home_offset: float = wam_data.RAIL_HOME_OFFSET) -> pin.SE3:
    """^S_B T at d = 0 (the base frame with the sled at its home), from (3.3)/(3.4)."""
    if side is Side.LEFT:
        return pin.SE3(np.eye(3), np.array([-home_offset, 0.0, 0.0]))
    return pin.SE3(np.diag([-1.0, -1.0, 1.0]), np.array([home_offset, 0.0, 0.0]))


def station_base(side: Side, d: float, home_offset: float = wam_data.RAIL_HOME_OFFSET) -> Matrix:
    """^S_B T (3.3)/(3.4) for a sled at d (m from its home), (4, 4)."""
    home = station_base_home(side, home_offset)
    return np.asarray((home * pin.SE3(np.eye(3), np.array([d, 0.0, 0.0]))).homogeneous)


def system_jacobian_base(j_arm: npt.ArrayLike) -> Matrix:
    """The 6×8 arm-on-rail Jacobian in base axes at the tool origin: ``[J_RTU, J_arm]`` (2.31)."""
    j = np.asarray(j_arm, dtype=np.float64)
    if j.shape != (6, 7):
        raise ControlError(f"arm Jacobian must be (6, 7), got {j.shape}")
    return np.hstack([RAIL_COLUMN_BASE[:, None], j])


def system_jacobian_tool(j_arm_base: npt.ArrayLike, r_base_tool: npt.ArrayLike) -> Matrix:
    """(2.32): the 6×8 system Jacobian in tool axes.

    The thesis multiplies the base-frame rail column by ^B_T R; a base-frame vector is expressed
    in tool axes by the transpose, ^T_B R = ^B_T Rᵀ, which is what is used here (for both the
    rail column and the arm's base-frame Jacobian, which gives Paul's ^T J_manip (2.30)).
    """
    r = np.asarray(r_base_tool, dtype=np.float64)
    rot = np.zeros((6, 6))
    rot[:3, :3] = r.T
    rot[3:, 3:] = r.T
    return rot @ system_jacobian_base(j_arm_base)


@dataclass(frozen=True, slots=True)
class RailLimits:
    """The rail's allowed travel and its boundary springs (C.2).

    lower/upper: track ends in rail coordinates, m (home at 0; the usable track is 4.3276 m).
    zone: the spring engages this far from an end, m (0.2977 m = 50,000 counts).
    stiffness: N/m (3 N/mm).
    """

    lower: float = 0.0
    upper: float = wam_data.RAIL_TRACK_LENGTH
    zone: float = wam_data.RAIL_BOUNDARY_ZONE
    stiffness: float = wam_data.RAIL_BOUNDARY_STIFFNESS

    def __post_init__(self) -> None:
        if not self.upper - self.lower > 2 * self.zone:
            raise ConfigError("rail limits leave no free travel between the two spring zones",
                              key="rail.limits", value=(self.lower, self.upper, self.zone),
                              expected="upper - lower > 2 * zone")
        if self.zone < 0 or self.stiffness < 0:
            raise ConfigError("rail spring zone and stiffness must be >= 0", key="rail.limits",
                              value=(self.zone, self.stiffness), expected=">= 0")


def rail_boundary_force(d: float, limits: RailLimits) -> float:
    """Virtual spring force on the sled, N along +d (C.2): pushes away from a near track end."""
    low = limits.lower + limits.zone
    high = limits.upper - limits.zone
    if d < low:
        return limits.stiffness * (low - d)
    if d > high:
        return -limits.stiffness * (d - high)
    return 0.0


def rail_setpoint(d_ref: float, force: float, stiffness: float) -> float:
    """(3.5): the position command that makes the stiff RTU servo act as a spring.

    The sled behaves like a spring of apparent ``stiffness`` (N/m) centred at ``d_ref``: to exert
    ``force`` (N along +d) it is commanded to ``d_ref + force / stiffness``. The thesis prints
    ``x = x_des - F/K``; with F the force the controller wants *on* the object along +d, the
    minus would move the sled away from the push it is asked for, so the sign here is +.
    """
    if not stiffness > 0:
        raise ControlError(f"rail apparent stiffness must be > 0 N/m, got {stiffness}")
    return d_ref + force / stiffness


def rail_realised_force(d_ref: float, d: float, stiffness: float) -> float:
    """The force the apparent spring of (3.5) realises at sled position d (Figure 4.15), N."""
    return stiffness * (d - d_ref)
