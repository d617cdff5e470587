"""Configuration of the WAM puck emulator (frozen dataclasses, loaded with ``wamcell.config``).

One :class:`BusConfig` is one WAM's CAN bus. Example TOML::

    control = "127.0.0.1:0"          # JSON-lines control channel ("" = none)

    [[buses]]
    name = "left"
    serve = "socketcand://127.0.0.1:29536/can0"
    ft = true
    [buses.pendant]
    mode = "manual"
    [[buses.faults]]
    kind = "drop"
    puck = 3
    count = 10

Choices where the reference leaves open questions are documented at each field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from wamcell.config import require

FaultKind = Literal[
    "drop", "delay", "duplicate", "corrupt", "stuck_position", "reset_to_monitor", "wrong_vers",
    "tx_loss", "bus_off",
]
FAULT_KINDS: tuple[str, ...] = (
    "drop", "delay", "duplicate", "corrupt", "stuck_position", "reset_to_monitor", "wrong_vers",
    "tx_loss", "bus_off",
)

#: libbarrett's wam7w home (zerocal.conf), rad: where the emulated arm is at power-up.
HOME: tuple[float, ...] = (0.0, -2.0, 0.0, 3.13, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FaultConfig:
    """One injectable fault (STYLE 7).

    ``puck`` 0 = every puck (or the whole bus for ``tx_loss``/``bus_off``). ``count`` = how
    many frames it affects (-1 = unlimited while active); ``probability`` per frame (seeded
    RNG, deterministic). Active from ``start_s`` after the emulator starts for
    ``duration_s`` (-1 = until cleared). ``prop`` limits reply faults to replies of one
    property id (-1 = any; 48 = the packed position replies). Per kind:

    * ``drop``/``duplicate`` -- a reply is not sent / sent twice;
    * ``delay`` -- a reply goes out ``value`` s later;
    * ``corrupt`` -- data byte ``byte`` of a reply is XORed with ``xor``;
    * ``stuck_position`` -- P reads stay frozen at their value when the fault started;
    * ``reset_to_monitor`` -- the puck reboots into monitor firmware once, at ``start_s``;
      ``value`` = 1 also loses its position counter (P = 0 at the current angle);
    * ``wrong_vers`` -- the puck reports VERS = ``value`` in main firmware;
    * ``tx_loss`` -- host-transmitted frames silently vanish (nobody on the bus sees them);
      ``puck`` selects directed frames to that node, ``prop`` frames of that property;
    * ``bus_off`` -- the bus is dead: no host frame arrives and nothing is sent; served
      buses also send a bus-off error frame to socketcand clients.
    """

    kind: FaultKind
    puck: int = 0
    count: int = -1
    probability: float = 1.0
    value: float = 0.0
    byte: int = 0
    xor: int = 0xFF
    start_s: float = 0.0
    duration_s: float = -1.0
    prop: int = -1

    def __post_init__(self) -> None:
        require(0 <= self.puck <= 31, "puck", self.puck, "a node id 0..31 (0 = all)")
        require(0.0 <= self.probability <= 1.0, "probability", self.probability, "0..1")
        require(self.count >= -1, "count", self.count, ">= -1")
        require(0 <= self.byte <= 7, "byte", self.byte, "a data byte index 0..7")
        require(0 <= self.xor <= 0xFF, "xor", self.xor, "a byte mask 0..255")
        require(self.kind != "delay" or self.value >= 0, "value", self.value, "a delay >= 0 s")


@dataclass(frozen=True)
class TimingConfig:
    """Bus timing model: 1 Mbit/s occupancy with worst-case bit stuffing, per-reply latency.

    ``pace``: wait until the modelled time before sending a reply. On simulated time this
    is exact; on real time it spins the final ``spin_s`` (CPU!) -- with ``pace = false`` the
    model still computes and reports times and utilisation but replies go out at once.
    """

    enabled: bool = True
    bit_rate: float = 1_000_000.0
    stuffing: bool = True
    reply_latency_s: float = 75e-6
    pace: bool = True

    def __post_init__(self) -> None:
        require(self.bit_rate > 0, "bit_rate", self.bit_rate, "> 0 bit/s")
        require(self.reply_latency_s >= 0, "reply_latency_s", self.reply_latency_s, ">= 0 s")


@dataclass(frozen=True)
class PendantConfig:
    """The operator. ``auto``: Shift-Idle ``idle_delay_s`` after start, Shift-Activate
    ``activate_delay_s`` after the host sets ZERO = 1 while IDLE. ``manual``: only commands."""

    mode: Literal["auto", "manual"] = "auto"
    idle_delay_s: float = 0.05
    activate_delay_s: float = 0.1
    #: how long PEN shows a pressed button before it reads "none" again
    button_hold_s: float = 0.2


@dataclass(frozen=True)
class SafetyConfig:
    #: reference §8.4: the heartbeat timeout and resulting state are unknown; the issue's
    #: choice is 50 ms of no group-3 position traffic while ACTIVE -> IDLE.
    heartbeat_timeout_s: float = 0.05
    #: a heartbeat check that fires more than this late (the emulator process itself was
    #: stalled) is made once more this long later, after the frames that waited are handled
    #: -- the host is not blamed for the emulator's stall (0 = judge at once)
    heartbeat_grace_s: float = 0.002
    #: VL2 exceeded -> IDLE; still above VL2 after this long -> E-stop (wiki)
    velocity_estop_s: float = 0.5
    #: the elbow point: this far along the forearm from the elbow (wiki: 350 mm)
    elbow_point_m: float = 0.35
    vers: int = 170

    def __post_init__(self) -> None:
        require(self.heartbeat_timeout_s > 0, "heartbeat_timeout_s", self.heartbeat_timeout_s, "> 0 s")
        require(self.heartbeat_grace_s >= 0, "heartbeat_grace_s", self.heartbeat_grace_s, ">= 0 s")


@dataclass(frozen=True)
class BusConfig:
    """One emulated WAM bus: motor pucks 1-7, safety 10, optional F/T 8 and hand 11-14."""

    name: str = "can0"
    #: ``socketcand://127.0.0.1:PORT/CHANNEL`` to serve, or ``socketcan://vcan0`` to attach
    serve: str = ""
    arm: Literal["wam7w"] = "wam7w"
    #: main-firmware VERS of the motor pucks (reference: default >= 175); per-puck overrides
    motor_vers: int = 201
    vers_overrides: dict[str, int] = field(default_factory=dict)
    #: VERS the monitor firmware reports (not documented; any value works with libbarrett)
    monitor_vers: int = 30
    #: SET STAT = 2 → silent this long, then READY (reference §8.12: unknown; btclient 0.5 s)
    wake_time_s: float = 0.5
    ft: bool = False
    hand: bool = False
    #: motor pucks keep P through an E-stop (their encoders stay powered), so libbarrett's
    #: ZERO = 1 shortcut after cleanUpAfterEstop stays correct (reference §7.10).
    keep_position_on_estop: bool = True
    initial_q: tuple[float, ...] = HOME
    #: stand-in plant (until the workcell plant is attached): per-joint inertia, kg·m²,
    #: and viscous friction, N·m·s/rad
    inertia: tuple[float, ...] = (2.0, 2.0, 0.6, 0.5, 0.05, 0.05, 0.01)
    damping: tuple[float, ...] = (1.0, 1.0, 0.5, 0.5, 0.05, 0.05, 0.02)
    #: IDLE brakes the motors resistively: motor torque = -brake * motor velocity, N·m·s/rad
    brake: float = 0.002
    #: physics sub-step when the emulator owns the stand-in plant, s
    physics_dt_s: float = 0.0005
    #: the owned plant is also advanced every this many seconds between bus events, so a
    #: reply after a quiet spell (the host's 1 s wake settle) does not wait for seconds of
    #: physics to catch up first -- tens of ms on a loaded machine, which a real puck never
    #: adds to its ~75 µs (0 = advance on bus events only)
    physics_keep_up_s: float = 0.01
    timing: TimingConfig = TimingConfig()
    pendant: PendantConfig = PendantConfig()
    safety: SafetyConfig = SafetyConfig()
    faults: tuple[FaultConfig, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        require(len(self.initial_q) == 7, "initial_q", self.initial_q, "7 joint angles, rad")
        require(len(self.inertia) == 7 and min(self.inertia) > 0, "inertia", self.inertia, "7 values > 0")
        require(len(self.damping) == 7 and min(self.damping) >= 0, "damping", self.damping, "7 values >= 0")
        require(self.physics_dt_s > 0, "physics_dt_s", self.physics_dt_s, "> 0 s")
        require(self.physics_keep_up_s >= 0, "physics_keep_up_s", self.physics_keep_up_s, ">= 0 s")
        require(self.motor_vers >= 132, "motor_vers", self.motor_vers, ">= 132 (tabulated firmware)")
        for key, vers in self.vers_overrides.items():
            require(key.isdigit() and 1 <= int(key) <= 14, "vers_overrides", key, "puck ids 1..14")
            require(vers >= 0, f"vers_overrides.{key}", vers, ">= 0")


@dataclass(frozen=True)
class EmulatorConfig:
    buses: tuple[BusConfig, ...] = (BusConfig(),)
    #: control channel ``HOST:PORT`` (loopback; port 0 = ephemeral), "" = none
    control: str = "127.0.0.1:0"
    #: candump log file ("" = none); with several buses each line carries the bus name
    log: str = ""
