"""What the per-arm daemon needs from its parts: small ports, so the daemon composes them and
tests drive it with fakes (STYLE 3). Adapters to the real drivers live in ``daemons.arm.adapters``.

Units: joint angles rad, rail position m, torques N·m, forces N, times s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from daemons.scenario import Gains
from daemons.states import State

Vector = npt.NDArray[np.float64]


class Pucks(Protocol):
    """One WAM's CAN bus, host side (the puck driver)."""

    async def start(self) -> None:
        """The libbarrett start-up: enumerate, wake, safety defaults, wait for IDLE→ACTIVE,
        define positions. Raises ``LinkError``/``DeviceError`` on failure."""
        ...

    async def read_positions(self) -> Vector:
        """GET P to group 4 and the seven packed replies, as joint angles q (7,), rad."""
        ...

    async def send_torques(self, tau: Vector) -> None:
        """Joint torques (7,), N·m, as packed torques to groups 1 and 2."""
        ...

    async def idle(self) -> None:
        """Torques to zero and the pucks to IDLE (best effort on a broken bus)."""
        ...


class Rail(Protocol):
    """One RTU's Galil (the rail driver)."""

    async def start(self) -> None:
        """Connect, identify, configure, home and move to the start position (A.3)."""
        ...

    async def exchange(self, target_m: float) -> float:
        """``TPX`` and ``PA`` to ``target_m`` in one instance (A.1.2); the measured position, m."""
        ...

    async def stop(self) -> None:
        """Stop the sled (``ST``), best effort."""
        ...


@dataclass(frozen=True)
class PeerRecord:
    """What one arm publishes on the ring each cycle (ARCHITECTURE step 4)."""

    side: str
    k: int                     #: its cycle number
    t: float                   #: its control time, s
    state: State
    tool: tuple[float, ...]    #: its tool pose in {S}, 4x4 row-major (16 values)
    object: tuple[float, ...]  #: its object pose estimate in {S}, 4x4 row-major
    trigger_at: float | None   #: the shared trigger (raised by the leader), s
    healthy: bool = True
    reason: str = ""


@dataclass(frozen=True)
class PeerView:
    record: PeerRecord
    age_s: float               #: how long ago it was written, s


class Ring(Protocol):
    """This arm's node of the replicated memory (shm_ring)."""

    async def publish(self, record: PeerRecord) -> None: ...

    def peer(self) -> PeerView | None:
        """The peer's latest record and its age, or ``None`` if none was ever seen."""
        ...


@dataclass(frozen=True)
class LawInput:
    """One cycle's input to the control law (see ``daemons.arm.control``)."""

    t: float
    q: Vector                  #: (8,) rail d, m, then joints 1-7, rad
    qd: Vector                 #: (8,)
    x_des: Vector              #: desired object pose in {S}, (4, 4)
    xd_des: Vector             #: desired object twist in {S}, (6,) linear then angular
    cooperative: bool          #: both arms share the object (else this arm alone, A.3)
    scale: float               #: 1 = full impedance; ramps to 0 on a graceful stop
    gains: Gains
    peer_tool: Vector | None = None  #: the peer's tool pose in {S}, (4, 4), if fresh


@dataclass(frozen=True)
class LawOutput:
    tau: Vector                #: (7,) joint torques, N·m
    rail_force: float          #: N, along the rail
    tool: Vector               #: this arm's tool pose in {S}, (4, 4)
    x: Vector                  #: object pose estimate in {S}, (4, 4)
    telemetry: dict[str, Vector | float] = field(default_factory=dict)
    #: e, ed, stiffness, f_stiff, f_obj, manip: (6,) each (see ``daemons.telemetry.ARM_CYCLE``)


class Law(Protocol):
    def compute(self, inp: LawInput) -> LawOutput: ...

    def home_object_pose(self, q: Vector) -> Vector:
        """The object pose this arm would report at ``q`` (the start of its grasp-state path)."""
        ...
