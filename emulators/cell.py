"""The emulated workcell of one scenario: the plant, its grasp operator, and the devices.

Built from the scenario (``wamcell.scenario``: the one typed schema of the core, which the arm
daemons and the experiment read too; no default of its own here). :func:`plant_config` maps the
scenario's reality (the real object, the environment, the encoder zero errors, the rails) onto
:class:`emulators.plant.config.PlantConfig`; :class:`SimCell` runs that plant on a clock with

* a **grasp operator**: a hand closes on the object once its tool has come to rest within
  ``grasp_within_m`` and ``grasp_within_rad`` of its grasp pose (the grasp state of A.3: the
  thesis's operator closed the Barrett Hands; here the hand closes by itself when the arm is
  there);
* **device stand-ins** (:class:`DirectPucks`, :class:`DirectRail`): the two ports of an arm
  daemon served straight from the plant, for runs where the CAN and Galil emulators are not
  in the loop. The pucks quantise to 4096 counts per motor revolution; the rail is a PT-mode
  servo at the Galil's TM sample time with the SP/AC limits of the scenario;
* **ground truth** for the reports (:meth:`SimCell.truth_record`).

The arms start at a pre-grasp posture, their tools ``pregrasp`` above their grasp poses, so each
arm goes to its grasp pose on its own before the trigger (A.3).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from controller.frames import matrix_rpy, rpy_matrix
from emulators.plant.config import (
    TYPICAL_RAIL,
    TYPICAL_WAM_JOINTS,
    ArmSetup,
    BarConfig,
    CornerConfig,
    GraspConfig,
    JointReality,
    ObjectConfig,
    PlantConfig,
    Pose,
    RailReality,
)
from emulators.plant.contact import Corner
from emulators.plant.geometry import pose_matrix
from emulators.plant.ik import reach
from emulators.plant.plant import Plant
from emulators.plant.wam_cell import IK_SEEDS, cell_model
from wamcell import wam_data
from wamcell.clock import Clock, SimClock, every
from wamcell.errors import ConfigError, DeviceError
from wamcell.links.base import ByteStream, CanLink
from wamcell.links.candump import CandumpWriter
from wamcell.links.memory import MemoryBus, memory_stream_pair
from wamcell.scenario import Arm, ObjectSpec, PlantSetup, Scenario, load
from wamcell.transmission import THESIS_TABLE_A1

Vector = npt.NDArray[np.float64]
SIDES = ("left", "right")
#: points along the pipe that meet the contact bodies: odd (one at the centre, symmetric) and
#: closer than the bar and the pipe are thick (1.24 m / 30 = 41 mm < 2 x (12.5 + 32) mm)
CONTACT_SAMPLES = 31
#: the pipe's outer diameter where the scenario gives none (0: unknown), m -- the contact
#: geometry needs one
UNKNOWN_OUTER_D = 0.02


def _active_since(safety: Any) -> float:
    """When a safety puck that is ACTIVE went ACTIVE, s on its clock (its last transition)."""
    return float(safety.transitions[-1][0]) if safety.transitions else -math.inf


def _norm(x: Vector) -> float:
    """``float(np.linalg.norm(x))`` of a float64 vector: its very steps (sqrt of x·x), without
    its per-call checks (the truth record takes a few per control cycle)."""
    return math.sqrt(float(x.dot(x)))


def _pose(m: Any) -> Pose:
    a = np.asarray(m, dtype=np.float64)
    return Pose(position=tuple(a[:3, 3].tolist()), rotation=tuple(a[:3, :3].ravel().tolist()))


def _v3(v: tuple[float, ...]) -> tuple[float, float, float]:
    return v[0], v[1], v[2]


def _v2(v: tuple[float, ...]) -> tuple[float, float]:
    return v[0], v[1]


def _object(spec: ObjectSpec, grasps: tuple[Pose, ...]) -> ObjectConfig:
    inertia = np.diag(np.asarray(spec.inertia, dtype=np.float64))
    axis = "xyz"[int(np.argmin(inertia))]  # a pipe's axis of symmetry has the smallest moment
    return ObjectConfig(mass=spec.mass, inertia=tuple(inertia.tolist()), axis=axis,  # type: ignore[arg-type]
                        length=spec.length, radius=(spec.outer_d or UNKNOWN_OUTER_D) / 2,
                        grasps=grasps, samples=CONTACT_SAMPLES)


def _joints(plant: PlantSetup, arm: Arm) -> JointReality:
    base = TYPICAL_WAM_JOINTS if plant.friction == "typical" else JointReality()
    return replace(base, encoder_offset=arm.zero_error)


def plant_config(scenario: Scenario) -> PlantConfig:
    """The plant of a (cell) scenario (see the scenario files)."""
    grasps = tuple(_pose(g.pose) for g in scenario.grasps)
    obj = _object(scenario.plant_object, grasps)
    start = scenario.path.start
    stand = Pose(position=_v3(start.position), rotation=tuple(rpy_matrix(start.rpy).ravel().tolist()))
    plant, r = scenario.plant, scenario.rail
    rail_base = TYPICAL_RAIL if plant.friction == "typical" else RailReality()
    rail = replace(rail_base, initial_position=r.initial_pa / r.counts_per_m)
    setups = [ArmSetup(joints=_joints(plant, arm), rail=rail) for arm in scenario.arms]
    env = scenario.environment
    corner = bar = None
    if (c := env.corner) is not None:
        corner = CornerConfig(
            position=_v3(c.nominal), offset=_v3(c.offset), yaw_offset=c.yaw_offset, half_width=c.length / 2,
            stiffness=c.stiffness, damping=c.damping, friction=c.friction, block_mass=c.block_mass,
            static_friction=c.static_friction, kinetic_friction=c.kinetic_friction)
    if (b := env.bar) is not None:
        bar = BarConfig(position=_v2(b.position), z_range=_v2(b.z_range), radius=b.radius,
                        stiffness=b.stiffness, damping=b.damping)
    return PlantConfig(
        substep=plant.substep, seed=plant.seed, gravity=-scenario.gravity[2],
        arm_links=plant.arm_links,
        left=setups[0], right=setups[1], object=obj,
        grasp=GraspConfig(stand_pose=stand), corner=corner, bar=bar)


def pregrasp_postures(cfg: PlantConfig, offset: tuple[float, float, float]) -> PlantConfig:
    """``cfg`` with each arm starting with its tool ``offset`` (m, {S}) away from its grasp pose
    (above it by default: the hands come down onto the pipe on its stand)."""
    cell = cell_model(cfg)
    setups = []
    for i, setup in enumerate((cfg.left, cfg.right)):
        layout = cell.arms[i]
        q = np.array(pin.neutral(cell.model), dtype=np.float64)
        q[layout.rail_q] = setup.rail.initial_position
        grasp = pose_matrix(cfg.grasp.stand_pose) @ pose_matrix(cfg.object.grasps[i])
        grasp[:3, 3] += offset
        target = pin.SE3(grasp)
        qa = reach(cell.model, layout, q, target, IK_SEEDS)
        setups.append(replace(setup, q0=tuple(float(x) for x in qa[layout.q_slice])))
    return replace(cfg, left=setups[0], right=setups[1])


@dataclass(frozen=True)
class CellOptions:
    pregrasp: tuple[float, float, float] = (0.0, 0.0, 0.1)  #: start offset from the grasp, m, {S}
    grasp_within_m: float = 0.01  #: a hand closes within this of its grasp pose ...
    grasp_within_rad: float = 0.1  #: ... turned less than this from it ...
    grasp_below: float = 0.02    #: ... once every joint is slower than this, rad/s
    servo_period_s: float = 0.001  #: the Galil's TM sample time
    parked_m: float = 0.05       #: emulated rails: the sled starts this far from home, m
    rest_period_s: float = 0.0005  #: how often a resting arm is put back in place, s
    #: False: no rest task -- the owner stepping the plant calls :meth:`SimCell.hold_resting`
    #: before every substep (the real-time cell server's pacer: the same per-substep rest as
    #: the simulated run, without a task waking every substep)
    rest_task: bool = True
    #: False: no Galil servo tasks on the clock -- the owner stepping the plant takes each
    #: rail's samples on plant time (:meth:`Galil1816.sample_until`; the real-time cell server's
    #: pacer, whose plant may fall behind wall time)
    galil_task: bool = True
    #: the puck emulators wait for each reply's modelled wire time (simulated time: exact);
    #: False sends a request's replies at once, as one burst (real time: a loop timer cannot
    #: wait 85 µs, it waits a whole millisecond per reply); the wire model still runs
    pace_replies: bool = True
    rail_kp: float = 2.7e5       #: PT-mode servo of the rail stand-in, N/m ...
    rail_kd: float = 9.0e3       #: ... and N·s/m (~60 rad/s for a 75 kg sled)


class TorqueDelay:
    """A real loop's position→torque delay, injected between the daemons and the plant.

    On the real cell the positions are read, the law computed and the torques sent; they act up
    to one period (2 ms at 500 Hz) after the positions were sampled, and the bus adds jitter.
    Scenario ``[plant]`` keys: ``torque_delay_s`` (fixed part, s) and ``torque_jitter_s`` (a
    uniform random extra in [0, jitter), drawn from ``torque_jitter_seed``, so a run stays
    deterministic). Each command reaches the plant ``delay + jitter`` after it was sent, on
    the running loop's clock; a command overtaken by a newer one is dropped (the puck keeps the
    latest torque it received).
    """

    def __init__(self, plant: Plant, delay_s: float, jitter_s: float, seed: int) -> None:
        if not (math.isfinite(delay_s) and math.isfinite(jitter_s)) or delay_s < 0 or jitter_s < 0:
            raise ConfigError("torque delay and jitter must be >= 0 s", key="plant.torque_delay_s",
                              value=(delay_s, jitter_s), expected=">= 0 s")
        self.plant, self.delay_s, self.jitter_s = plant, delay_s, jitter_s
        self._apply_now = plant.set_joint_torques
        self._rng = np.random.default_rng(seed)
        self._sent: dict[int, int] = {}
        self._applied: dict[int, int] = {}

    @classmethod
    def install(cls, plant: Plant, delay: float, jitter: float = 0.0, seed: int = 0
                ) -> TorqueDelay | None:
        """Wrap ``plant.set_joint_torques`` if a delay or jitter (s) is asked for."""
        if delay == 0.0 and jitter == 0.0:
            return None
        d = cls(plant, delay, jitter, seed)
        plant.set_joint_torques = d  # type: ignore[method-assign]
        return d

    def __call__(self, arm: int, tau: Sequence[float] | Vector) -> None:
        lag = self.delay_s + (float(self._rng.uniform(0.0, self.jitter_s)) if self.jitter_s else 0.0)
        seq = self._sent.get(arm, 0) + 1
        self._sent[arm] = seq
        cmd = np.array(tau, dtype=np.float64)
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:  # no loop (a test driving the plant by hand): at once
            self._apply(arm, seq, cmd)
            return
        loop.call_at(loop.time() + lag, self._apply, arm, seq, cmd)

    def _apply(self, arm: int, seq: int, tau: Vector) -> None:
        if seq <= self._applied.get(arm, 0):
            return
        self._applied[arm] = seq
        self.plant.sync()
        self._apply_now(arm, tau)


class SimCell:
    """The plant of one scenario, its grasp operator and device stand-ins, on ``clock``."""

    def __init__(self, scenario: Scenario | str | Path, clock: Clock, options: CellOptions | None = None, *,
                 devices: str = "emulated", log_dir: Path | None = None) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load(scenario)
        if self.scenario.kind != "cell":
            raise ConfigError(f"{self.scenario.source}: SimCell builds the two-WAM cell, "
                              f"not {self.scenario.kind!r}")
        if devices not in ("emulated", "direct"):
            raise ConfigError(f"devices = {devices!r} (expected 'emulated' or 'direct')", key="devices")
        self.options = options or CellOptions()
        self.clock = clock
        self.devices = devices
        config = pregrasp_postures(plant_config(self.scenario), self.options.pregrasp)
        if devices == "emulated":  # the sled waits near its home switch until the Galil homes it
            config = replace(config, left=replace(config.left, rail=replace(
                config.left.rail, initial_position=self.options.parked_m)), right=replace(
                config.right, rail=replace(config.right.rail, initial_position=self.options.parked_m)))
        self.config = config
        self.plant = Plant(cell_model(self.config), self.config)
        r = self.config.object.radius
        self._seat_offset = np.array([0.0, -r, r])  # the seat in the corner frame, m
        self._seat_made: tuple[Corner, int, Vector] | None = None  # see _seat
        p = self.scenario.plant
        self.torque_delay = TorqueDelay.install(self.plant, p.torque_delay_s, p.torque_jitter_s,
                                                p.torque_jitter_seed)
        self._tasks: list[asyncio.Task[None]] = []
        self._galil_ends: dict[str, ByteStream] = {}
        self._memory_buses: dict[str, MemoryBus] = {}
        self._servers: list[Any] = []
        self._writers: list[CandumpWriter] = []
        self.buses: dict[str, Any] = {}
        self.galils: dict[str, Any] = {}
        self.can_links: dict[str, CanLink] = {}
        self.galil_streams: dict[str, ByteStream] = {}
        self.rails: dict[str, DirectRail] = {}
        self.pucks: dict[str, DirectPucks] = {}
        self.grasped_at: dict[str, float] = {}
        self._resting: set[str] | None = None
        if devices == "direct":
            self.rails = {s: DirectRail(self, i) for i, s in enumerate(SIDES)}
            self.pucks = {s: DirectPucks(self, i) for i, s in enumerate(SIDES)}
        else:
            self._attach_buses(log_dir)
            self._attach_galils()

    async def serve(self) -> dict[str, dict[str, str]]:
        """Serve the emulated devices on 127.0.0.1 for daemons in other processes: each CAN bus
        with the socketcand protocol, each Galil on TCP (ephemeral ports). Returns the URLs,
        ``{"can": {side: url}, "galil": {side: url}}``. Call after :meth:`start`."""
        from emulators.galil1816.transport import TcpServer
        from wamcell.links.socketcand_server import SocketcandServer

        urls: dict[str, dict[str, str]] = {"can": {}, "galil": {}}
        for side in SIDES:
            can = SocketcandServer(channel=side, bus=self._memory_buses[side])
            await can.start()
            galil = TcpServer(self.galils[side])
            await galil.start()
            self._servers += [can, galil]
            urls["can"][side] = can.url
            urls["galil"][side] = galil.url
        return urls

    def _attach_buses(self, log_dir: Path | None) -> None:
        """Each arm's pucks on an in-memory CAN bus (the WAM puck emulator on the plant); the
        host's attachment goes to :attr:`can_links`. With ``log_dir`` every frame of each bus
        goes to ``can-<side>.log`` in candump format."""
        from emulators.plant.ports import ArmPort
        from emulators.wam_puck.bus import WamBusEmulator
        from emulators.wam_puck.config import BusConfig, TimingConfig

        for i, side in enumerate(SIDES):
            bus = MemoryBus(side)
            self._memory_buses[side] = bus
            if log_dir is not None:
                writer = CandumpWriter(log_dir / f"can-{side}.log", channel=side)
                self._writers.append(writer)
                bus.add_tap(writer.tap)
            cfg = BusConfig(name=side, initial_q=self.config_q0(i), seed=i,
                            timing=TimingConfig(pace=self.options.pace_replies))
            self.buses[side] = WamBusEmulator(cfg, bus.attach("pucks"), self.clock,
                                              plant=ArmPort(self.plant, i), own_plant=False)
            self.can_links[side] = bus.attach("host")

    def _attach_galils(self) -> None:
        """Each rail's Galil 1816 emulator on the plant's sled, served on an in-memory stream;
        the host's end goes to :attr:`galil_streams`."""
        from emulators.galil1816.device import Galil1816
        from emulators.plant.ports import RailPort

        for i, side in enumerate(SIDES):
            self.galils[side] = Galil1816(self.clock, rail=RailPort(self.plant, i))
            device_end, host_end = memory_stream_pair(f"galil-{side}")
            self._galil_ends[side] = device_end
            self.galil_streams[side] = host_end

    def config_q0(self, arm: int) -> tuple[float, ...]:
        """Where arm ``arm``'s joints start (true angles), rad."""
        return tuple((self.config.left, self.config.right)[arm].q0)

    async def start(self) -> None:
        now = self.clock.now
        if isinstance(self.clock, SimClock):  # the same reading without a loop lookup per call
            now = asyncio.get_running_loop().time
        self.plant.attach_clock(now)
        from emulators.galil1816.transport import serve

        self._tasks = [asyncio.ensure_future(self._operator()),
                       *(asyncio.ensure_future(r.servo()) for r in self.rails.values()),
                       *(asyncio.ensure_future(b.run()) for b in self.buses.values()),
                       *(asyncio.ensure_future(g.run()) for g in self.galils.values()
                         if self.options.galil_task),
                       *(asyncio.ensure_future(serve(self.galils[s], end))
                         for s, end in self._galil_ends.items())]
        if self.buses and self.options.rest_task:
            self._tasks.append(asyncio.ensure_future(self._rest_until_active()))

    def hold_resting(self, now: float | None = None) -> bool:
        """Put every arm whose safety puck has not yet been ACTIVE back at its start posture,
        at rest (what :meth:`_rest_until_active` does each rest period); False once none is
        resting any more. For an owner that steps the plant itself (``rest_task=False``).

        ``now``: the plant's time on the cell's clock, s, when the owner lets it fall behind
        the clock (the real-time cell's pacer). An arm whose safety puck went ACTIVE after
        ``now`` stays at rest: for the plant that Shift-Activate has not happened yet, and
        releasing it early would let it fall, torqueless, through the time the plant has yet
        to catch up (the motor pucks take torques only once ACTIVE, from the host's next
        frame; issue 17: an arm is held when it becomes ACTIVE)."""
        from wamcell.protocols.puck.states import SafetyMode

        if not self.buses:
            return False
        resting = self._resting
        if resting is None:
            resting = self._resting = set(self.buses)
        if not resting:
            return False
        for side in [s for s in resting if self.buses[s].safety.mode == SafetyMode.ACTIVE]:
            if now is None or _active_since(self.buses[side].safety) <= now:
                resting.discard(side)
        if resting:
            p = self.plant
            for i, side in enumerate(SIDES):
                if side in resting:  # in place: the state set_state would make, without two copies
                    p.hold_arm(i, self.config_q0(i))
        return bool(resting)

    async def _rest_until_active(self) -> None:
        """Until its safety puck goes ACTIVE an arm rests where it was placed (a real WAM sits
        on its stops at home; here the pre-grasp posture is held), so start-up does not let it
        fall while the host wakes the pucks. On simulated time the rests run as loop callbacks
        (:func:`wamcell.clock.every`: the same timers and turns as a task's sleeps, without
        a task wake-up every rest period)."""
        from wamcell.protocols.puck.states import SafetyMode

        p = self.plant
        waiting = set(self.buses)
        q0 = [np.array(self.config_q0(i), dtype=np.float64) for i in range(len(SIDES))]
        t = self.clock.now()
        step = max(p.substep, self.options.rest_period_s)

        def hold() -> None:
            for i, side in enumerate(SIDES):
                if side in waiting:
                    if self.buses[side].safety.mode == SafetyMode.ACTIVE:
                        waiting.discard(side)
                        continue
                    p.hold_arm(i, q0[i])  # in place: the same state set_state would make

        def rest() -> float | None:  # one wake-up of the loop below: sync, then hold again
            nonlocal t
            p.sync()
            if not waiting:
                return None
            hold()
            t += step
            return t

        if waiting:
            hold()
            t += step
            await every(self.clock, rest, t)

    async def stop(self) -> None:
        for server in self._servers:
            await server.aclose()
        self._servers = []
        for b in self.buses.values():
            b.stop()
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        self._tasks = []
        for w in self._writers:
            await w.aclose()

    async def _operator(self) -> None:
        """Close each hand once its arm has come to rest at its grasp pose."""
        p, o = self.plant, self.options
        nominals = [pin.SE3(pose_matrix(self.config.object.grasps[i])) for i in range(len(SIDES))]  # once
        t = self.clock.now()
        while len(self.grasped_at) < len(SIDES):
            t += 0.01
            await self.clock.sleep_until(t)
            p.sync()
            for i, side in enumerate(SIDES):
                if side in self.grasped_at:
                    continue
                err = nominals[i].actInv(p.grasps.tool_in_object(i, p.q))
                slow = float(np.max(np.abs(p.joint_velocities(i)))) < o.grasp_below
                turned = float(np.linalg.norm(pin.log3(err.rotation)))
                near = float(np.linalg.norm(err.translation)) < o.grasp_within_m
                if near and turned < o.grasp_within_rad and slow:
                    with contextlib.suppress(DeviceError):
                        p.grasp(i)
                        self.grasped_at[side] = self.clock.now()

    def _seat(self, corner: Corner) -> Vector:
        """Where the pipe's axis sits in ``corner`` (x, y, z in {S}, m; yaw, rad), a new array;
        made again only when the corner has moved (its rotation is fixed)."""
        made = self._seat_made
        if made is None or made[0] is not corner or made[1] != corner.moves:
            seat = np.zeros(4)
            rot = corner.rotation
            seat[:3] = corner.origin + rot @ self._seat_offset
            seat[3] = math.atan2(rot[1, 0], rot[0, 0])
            made = self._seat_made = (corner, corner.moves, seat)
        return made[2].copy()

    def truth_record(self) -> dict[str, Any]:
        """Ground truth now, with the fields of the ``CellTruth`` telemetry channel."""
        self.plant.sync()
        tr = self.plant.truth_sample()  # the fields of plant.truth() this record needs
        pose = tr.object_pose
        f_int = tr.internal_wrench
        internal = 0.0
        if f_int.size >= 9:  # the larger of the two hands' internal (squeezing) forces
            internal = max(_norm(f_int[0:3]), _norm(f_int[6:9]))
        disp, largest = np.zeros(3), 0.0  # the displacement of the body pushed the furthest
        for c in tr.contacts:
            size = _norm(c.displacement)
            if size > largest:
                disp, largest = np.asarray(c.displacement), size
        seat = np.zeros(4)
        for body in self.plant.contact_bodies:
            if isinstance(body, Corner):  # the pipe's axis one outer radius off floor and wall
                seat = self._seat(body)
        return {
            "t": self.clock.now(),
            "object": np.concatenate((pose[:3, 3], matrix_rpy(pose[:3, :3]))),
            "contact": tr.contact_wrench, "contact_force": _norm(tr.contact_wrench[:3]),
            "internal_force": internal, "env_displacement": disp, "seat": seat,
        }


class DirectPucks:
    """One WAM's pucks served straight from the plant (no CAN): the daemon's ``Pucks`` port."""

    def __init__(self, cell: SimCell, arm: int) -> None:
        self.cell, self.arm = cell, arm
        ratios = np.array(THESIS_TABLE_A1.joint_magnitudes)
        self.quantum = 2 * math.pi / wam_data.ENCODER_COUNTS_PER_REV / ratios

    async def start(self) -> None:
        await asyncio.sleep(0)

    async def read_positions(self) -> Vector:
        self.cell.plant.sync()
        q = self.cell.plant.joint_positions(self.arm)
        return np.asarray(np.round(q / self.quantum) * self.quantum)

    async def send_torques(self, tau: Vector) -> None:
        self.cell.plant.sync()
        self.cell.plant.set_joint_torques(self.arm, tau)

    async def idle(self) -> None:
        self.cell.plant.sync()
        self.cell.plant.set_joint_torques(self.arm, np.zeros(wam_data.WAM_DOF))


class DirectRail:
    """One rail served straight from the plant (no Galil): a PT-mode position servo whose
    reference moves to each new target within SP and AC (A.3, 3.2), at the TM sample time."""

    def __init__(self, cell: SimCell, arm: int) -> None:
        self.cell, self.arm = cell, arm
        rail = cell.scenario.rail
        self.quantum = 1.0 / rail.counts_per_m
        self.speed = rail.speed / rail.counts_per_m
        self.accel = rail.accel / rail.counts_per_m
        self.target = self.ref = cell.plant.rail_position(arm)
        self.ref_v = 0.0
        self.running = True

    async def start(self) -> None:  # homing: the plant starts the sled at its start position
        await asyncio.sleep(0)

    async def exchange(self, target_m: float) -> float:
        self.target = float(target_m)
        self.cell.plant.sync()
        return float(round(self.cell.plant.rail_position(self.arm) / self.quantum) * self.quantum)

    async def stop(self) -> None:
        self.target = self.ref
        self.running = False

    def _profile(self, dt: float) -> None:
        """Move the reference toward the target: accelerate, cruise at SP, brake in time."""
        gap = self.target - self.ref
        brake = self.ref_v**2 / (2 * self.accel)
        want = math.copysign(self.speed, gap) if abs(gap) > brake else 0.0
        step_v = self.accel * dt
        dv = min(max(want - self.ref_v, -step_v), step_v)  # np.clip's value, on floats
        self.ref_v += dv
        step = self.ref_v * dt
        if abs(step) >= abs(gap):
            self.ref, self.ref_v = self.target, 0.0
        else:
            self.ref += step

    async def servo(self) -> None:
        """The servo every ``servo_period_s`` until cancelled (on simulated time as loop
        callbacks: :func:`wamcell.clock.every`, the same timers and turns)."""
        o, p = self.cell.options, self.cell.plant
        t = self.cell.clock.now()

        def sample() -> float:
            nonlocal t
            self._profile(o.servo_period_s)
            p.sync()
            x, v = p.rail_position(self.arm), p.rail_velocity(self.arm)
            p.set_rail_force(self.arm, o.rail_kp * (self.ref - x) + o.rail_kd * (self.ref_v - v))
            t += o.servo_period_s
            return t

        t += o.servo_period_s
        await every(self.cell.clock, sample, t)


def planar_plant(scenario: Scenario) -> Plant:
    """The 2-D cell of a planar scenario (4.1.1), both hands holding the object at the path's
    start; the arms are imaginary (no devices): read and drive the plant directly."""
    from emulators.plant.planar import PlanarConfig, planar_cell

    p, start = scenario.planar, scenario.path.start
    if p is None:
        raise ConfigError(f"{scenario.source}: planar_plant builds the cell of a planar scenario, "
                          f"not {scenario.kind!r}")
    grasps = [g.pose[0][3] for g in scenario.grasps]
    return planar_cell(PlanarConfig(
        link_lengths=(p.link_m[0], p.link_m[1]), link_masses=(p.link_mass_kg,) * 2,
        base_separation=p.base_separation_m, object_length=grasps[1] - grasps[0],
        object_mass=scenario.object.mass, object_pose=(start.position[0], start.position[1], start.rpy[2]),
        seed=scenario.plant.seed))
