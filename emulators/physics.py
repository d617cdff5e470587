"""The contract between the device emulators and the physics behind them.

The puck emulator of one WAM sees its arm as a :class:`JointPlant`; the Galil emulator of one
rail sees its sled as a :class:`RailAxis`. The workcell plant (``emulators.plant``) implements
both for two arms on two rails; until it is used, each emulator ships a small stand-in with the
same interface (a per-joint inertia model, a sled mass model).

Time: the owner of the physics advances it (``step``) on the shared clock; devices read the
latest sensor values and set actuator inputs, which act as a zero-order hold until the next
step. All quantities are SI and joint-side (not motor-side): the emulators convert with
``wamcell.transmission`` (drive ratios, thesis Table A.1).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

Vector = npt.NDArray[np.float64]


@runtime_checkable
class JointPlant(Protocol):
    """One arm's joints as its motor pucks see them."""

    #: number of joints (7 for the WAM)
    dof: int

    def joint_positions(self) -> Vector:
        """Joint angles q, rad, shape (dof,), as the plant has them (before quantisation)."""
        ...

    def joint_velocities(self) -> Vector:
        """Joint velocities, rad/s, shape (dof,)."""
        ...

    def set_joint_torques(self, tau: Vector) -> None:
        """Joint torques applied by the motors from now on, N·m, shape (dof,)."""
        ...


@runtime_checkable
class RailAxis(Protocol):
    """One rail sled as its Galil servo sees it (one axis, along the track)."""

    def position(self) -> float:
        """Sled position along the track, m; 0 is the encoder's index mark next to the home
        switch (so after homing the controller's TP is 0 here)."""
        ...

    def velocity(self) -> float:
        """Sled velocity along the track, m/s."""
        ...

    def set_force(self, force: float) -> None:
        """Motor force on the sled from now on, N (after the amplifier's saturation)."""
        ...
