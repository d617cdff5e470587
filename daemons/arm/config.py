"""The per-arm daemon's configuration (``wamcell-arm --config left.toml``), via ``wamcell.config``.

Example ``left.toml``::

    side = "left"
    scenario = "insertion"                 # a name under scenarios/ or a .toml path
    can = "socketcand://127.0.0.1:29536/left"
    galil = "tcp://127.0.0.1:4023"
    telemetry = "left.mcap"                # per-cycle records (MCAP); "" = none
    candump = "can-left.log"               # the CAN traffic this daemon sees; "" = none
    [ring]
    node_id = 0
    [ring.zenoh]
    listen = ["tcp/127.0.0.1:7447"]

The left arm leads: it raises the shared trigger (A.3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from shm_ring.config import RingConfig
from wamcell.config import require


@dataclass(frozen=True)
class ArmConfig:
    side: Literal["left", "right"]
    scenario: str = "insertion"
    can: str = "socketcand://127.0.0.1:29536/can0"
    galil: str = "tcp://127.0.0.1:23"
    #: definePosition angles (rad); empty: the driver's default home
    home: tuple[float, ...] = ()
    telemetry: str = ""
    candump: str = ""
    #: the loop statistics and the outcome as JSON at exit ("" = none)
    result: str = ""
    #: RealClock's final spin before each release point, s (ARCHITECTURE "Timing")
    spin_s: float = 0.0003
    #: enumeration window per puck id, s: libbarrett's 1 ms suits a CAN card; a bus served
    #: over TCP (socketcand) needs more
    probe_window_s: float = 0.001
    #: per-cycle wait for the seven position replies, s
    cycle_timeout_s: float = 0.0015
    #: per-cycle wait for the Galil's TPX;PA reply, s
    rail_timeout_s: float = 0.02
    #: wait for the Galil's reply to any other command (homing polls, configuration), s
    rail_command_timeout_s: float = 1.0
    ring: RingConfig = field(default_factory=RingConfig)

    @property
    def leader(self) -> bool:
        return self.side == "left"

    @property
    def peer_side(self) -> str:
        return "right" if self.side == "left" else "left"

    def __post_init__(self) -> None:
        require(len(self.home) in (0, 7), "home", self.home, "7 joint angles (rad) or none")
        require(0 <= self.spin_s <= 0.002, "spin_s", self.spin_s, "0 .. 0.002 s")
        require(self.ring.node_id == (0 if self.side == "left" else 1), "ring.node_id",
                self.ring.node_id, "0 for the left arm, 1 for the right")
