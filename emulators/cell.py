"""The emulated workcell of one scenario: the plant, its grasp operator, and the devices.

Built from the scenario file read as *data* (``wamcell.scenario_file``) -- the emulators and the
arm daemons share the experiment, never code. :func:`plant_config` maps the scenario's reality
(the real object, the environment, the encoder zero errors, the rails) onto
:class:`emulators.plant.config.PlantConfig`; :class:`SimCell` runs that plant on a clock with

* a **grasp operator**: a hand closes on the object once its tool has come to rest within
  ``grasp_within_m`` of its grasp pose (the grasp state of A.3: the thesis's operator closed
  the Barrett Hands; here the hand closes by itself when the arm is there);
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
from collections.abc import Mapping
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
from emulators.plant.geometry import pose_matrix
from emulators.plant.ik import reach
from emulators.plant.plant import Plant
from emulators.plant.wam_cell import IK_SEEDS, cell_model
from wamcell import wam_data
from wamcell.clock import Clock
from wamcell.errors import ConfigError, DeviceError
from wamcell.links.base import CanLink
from wamcell.links.candump import CandumpWriter
from wamcell.links.memory import MemoryBus
from wamcell.scenario_file import read_scenario_tables

Vector = npt.NDArray[np.float64]
SIDES = ("left", "right")


def _pose(m: Any) -> Pose:
    a = np.asarray(m, dtype=np.float64)
    return Pose(position=tuple(a[:3, 3].tolist()), rotation=tuple(a[:3, :3].ravel().tolist()))


def _object(t: Mapping[str, Any], grasps: tuple[Pose, ...]) -> ObjectConfig:
    inertia = np.diag(np.asarray(t["inertia"], dtype=np.float64))
    axis = "xyz"[int(np.argmin(inertia))]  # a pipe's axis of symmetry has the smallest moment
    return ObjectConfig(mass=float(t["mass"]), inertia=tuple(inertia.tolist()), axis=axis,  # type: ignore[arg-type]
                        length=float(t["length"]), radius=float(t.get("outer_d", 0.02)) / 2,
                        grasps=grasps)


def _joints(plant: Mapping[str, Any], arm: Mapping[str, Any]) -> JointReality:
    base = TYPICAL_WAM_JOINTS if plant.get("friction", "none") == "typical" else JointReality()
    return replace(base, encoder_offset=tuple(arm.get("zero_error", ())))


def plant_config(tables: Mapping[str, Any]) -> PlantConfig:
    """The plant of a (cell) scenario, from its tables (see the scenario files)."""
    grasps = tuple(_pose(tables["grasp"][s]["pose"]) for s in SIDES)
    obj = _object(tables.get("plant_object", tables["object"]), grasps)
    path = tables["path"]
    stand = Pose(position=tuple(path["start"]),
                 rotation=tuple(rpy_matrix(path.get("start_rpy", (0, 0, 0))).ravel().tolist()))
    plant = tables.get("plant", {})
    rail_t = tables.get("rail", {})
    counts = float(rail_t.get("counts_per_m", wam_data.RAIL_COUNTS_PER_M))
    rail_base = TYPICAL_RAIL if plant.get("friction", "none") == "typical" else RailReality()
    rail = replace(rail_base, initial_position=float(rail_t.get("initial_pa", 314500)) / counts)
    arms = tables.get("arm", {})
    setups = [ArmSetup(joints=_joints(plant, arms.get(s, {})), rail=rail) for s in SIDES]
    env = tables.get("environment", {})
    corner = bar = None
    if "corner" in env:
        c = env["corner"]
        corner = CornerConfig(
            position=tuple(c["nominal"]), offset=tuple(c["offset"]),
            yaw_offset=float(c.get("yaw_offset", 0.0)),
            half_width=float(c["length"]) / 2, stiffness=float(c["stiffness"]),
            damping=float(c.get("damping", 0.0)), friction=float(c.get("friction", 0.3)),
            block_mass=float(c["block_mass"]), static_friction=float(c["static_friction"]),
            kinetic_friction=float(c["kinetic_friction"]))
    if "bar" in env:
        b = env["bar"]
        bar = BarConfig(position=tuple(b["position"]), z_range=tuple(b["z_range"]),
                        radius=float(b["radius"]), stiffness=float(b["stiffness"]),
                        damping=float(b.get("damping", 0.0)))
    return PlantConfig(
        substep=float(plant.get("substep", 0.0005)), seed=int(plant.get("seed", 0)),
        gravity=-float(tables.get("gravity", (0, 0, -9.81))[2]),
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
    grasp_below: float = 0.02    #: ... once every joint is slower than this, rad/s
    servo_period_s: float = 0.001  #: the Galil's TM sample time
    rail_kp: float = 2.7e5       #: PT-mode servo of the rail stand-in, N/m ...
    rail_kd: float = 9.0e3       #: ... and N·s/m (~60 rad/s for a 75 kg sled)


class SimCell:
    """The plant of one scenario, its grasp operator and device stand-ins, on ``clock``."""

    def __init__(self, scenario: str | Path, clock: Clock, options: CellOptions | None = None) -> None:
        self.tables = read_scenario_tables(scenario)
        if self.tables.get("kind", "cell") != "cell":
            raise ConfigError(f"{scenario}: SimCell builds the two-WAM cell, not {self.tables['kind']!r}")
        self.options = options or CellOptions()
        self.clock = clock
        self.config = pregrasp_postures(plant_config(self.tables), self.options.pregrasp)
        self.plant = Plant(cell_model(self.config), self.config)
        self.rails = {s: DirectRail(self, i) for i, s in enumerate(SIDES)}
        self.pucks = {s: DirectPucks(self, i) for i, s in enumerate(SIDES)}
        self._tasks: list[asyncio.Task[None]] = []
        self._writers: list[CandumpWriter] = []
        self.buses: dict[str, Any] = {}
        self.grasped_at: dict[str, float] = {}

    def attach_buses(self, log_dir: Path | None = None) -> dict[str, CanLink]:
        """Put each arm's pucks on an in-memory CAN bus (the WAM puck emulator on the plant);
        returns the host's attachment per side. With ``log_dir`` every frame of each bus goes
        to ``can-<side>.log`` in candump format. Call before :meth:`start`."""
        from emulators.plant.ports import ArmPort
        from emulators.wam_puck.bus import WamBusEmulator
        from emulators.wam_puck.config import BusConfig

        hosts: dict[str, CanLink] = {}
        for i, side in enumerate(SIDES):
            bus = MemoryBus(side)
            if log_dir is not None:
                writer = CandumpWriter(log_dir / f"can-{side}.log", channel=side)
                self._writers.append(writer)
                bus.add_tap(writer.tap)
            cfg = BusConfig(name=side, initial_q=self.config_q0(i), seed=i)
            self.buses[side] = WamBusEmulator(cfg, bus.attach("pucks"), self.clock,
                                              plant=ArmPort(self.plant, i), own_plant=False)
            hosts[side] = bus.attach("host")
        return hosts

    def config_q0(self, arm: int) -> tuple[float, ...]:
        """Where arm ``arm``'s joints start (true angles), rad."""
        return tuple((self.config.left, self.config.right)[arm].q0)

    async def start(self, *, direct_rails: bool = True) -> None:
        """Start the plant's clock, the grasp operator, the buses and (``direct_rails``) the
        rail stand-ins; without them the rails are someone else's (``emulators.cell_server``
        puts a Galil 1816 emulator on each)."""
        self.plant.attach_clock(self.clock.now)
        rails = self.rails.values() if direct_rails else ()
        self._tasks = [asyncio.ensure_future(self._operator()),
                       *(asyncio.ensure_future(r.servo()) for r in rails),
                       *(asyncio.ensure_future(b.run()) for b in self.buses.values())]
        if self.buses:
            self._tasks.append(asyncio.ensure_future(self._rest_until_active()))

    async def _rest_until_active(self) -> None:
        """Until its safety puck goes ACTIVE an arm rests where it was placed (a real WAM sits
        on its stops at home; here the pre-grasp posture is held), so start-up does not let it
        fall while the host wakes the pucks."""
        from wamcell.protocols.puck.states import SafetyMode

        p = self.plant
        waiting = set(self.buses)
        t = self.clock.now()
        while waiting:
            q, v = p.q, p.v
            for i, side in enumerate(SIDES):
                if side in waiting:
                    if self.buses[side].safety.mode == SafetyMode.ACTIVE:
                        waiting.discard(side)
                        continue
                    layout = p.cell.arms[i]
                    q[layout.q_slice] = self.config_q0(i)
                    v[layout.v_slice] = 0.0
            p.set_state(q, v)
            t += p.substep
            await self.clock.sleep_until(t)
            p.sync()

    async def stop(self) -> None:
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
        t = self.clock.now()
        while len(self.grasped_at) < len(SIDES):
            t += 0.01
            await self.clock.sleep_until(t)
            p.sync()
            for i, side in enumerate(SIDES):
                if side in self.grasped_at:
                    continue
                nominal = pin.SE3(pose_matrix(self.config.object.grasps[i]))
                err = nominal.actInv(p.grasps.tool_in_object(i, p.q))
                slow = float(np.max(np.abs(p.joint_velocities(i)))) < o.grasp_below
                if float(np.linalg.norm(err.translation)) < o.grasp_within_m and slow:
                    with contextlib.suppress(DeviceError):
                        p.grasp(i)
                        self.grasped_at[side] = self.clock.now()

    def truth_record(self) -> dict[str, Any]:
        """Ground truth now, with the fields of the ``CellTruth`` telemetry channel."""
        self.plant.sync()
        tr = self.plant.truth()
        pose = tr.object_pose
        f_int = tr.internal_wrench
        internal = 0.0
        if f_int.size >= 9:  # the larger of the two hands' internal (squeezing) forces
            internal = max(float(np.linalg.norm(f_int[0:3])), float(np.linalg.norm(f_int[6:9])))
        disp = np.zeros(3)
        for c in tr.contacts:
            if float(np.linalg.norm(c.displacement)) > float(np.linalg.norm(disp)):
                disp = np.asarray(c.displacement)
        return {
            "t": self.clock.now(),
            "object": np.concatenate((pose[:3, 3], matrix_rpy(pose[:3, :3]))),
            "contact": tr.contact_wrench, "contact_force": float(np.linalg.norm(tr.contact_wrench[:3])),
            "internal_force": internal, "env_displacement": disp,
        }


class DirectPucks:
    """One WAM's pucks served straight from the plant (no CAN): the daemon's ``Pucks`` port."""

    def __init__(self, cell: SimCell, arm: int) -> None:
        self.cell, self.arm = cell, arm
        ratios = np.array([42.0, 28.25, 28.25, 18.0, 9.7, 9.7, 14.93])  # Table A.1, |N|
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
        rail = cell.tables.get("rail", {})
        counts = float(rail.get("counts_per_m", wam_data.RAIL_COUNTS_PER_M))
        self.quantum = 1.0 / counts
        self.speed = float(rail.get("speed", 100000)) / counts
        self.accel = float(rail.get("accel", 256000)) / counts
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
        dv = float(np.clip(want - self.ref_v, -self.accel * dt, self.accel * dt))
        self.ref_v += dv
        step = self.ref_v * dt
        if abs(step) >= abs(gap):
            self.ref, self.ref_v = self.target, 0.0
        else:
            self.ref += step

    async def servo(self) -> None:
        o, p = self.cell.options, self.cell.plant
        t = self.cell.clock.now()
        while True:
            t += o.servo_period_s
            await self.cell.clock.sleep_until(t)
            self._profile(o.servo_period_s)
            p.sync()
            x, v = p.rail_position(self.arm), p.rail_velocity(self.arm)
            p.set_rail_force(self.arm, o.rail_kp * (self.ref - x) + o.rail_kd * (self.ref_v - v))


def planar_plant(scenario: str | Path) -> Plant:
    """The 2-D cell of a planar scenario (4.1.1), both hands holding the object at the path's
    start; the arms are imaginary (no devices): read and drive the plant directly."""
    from emulators.plant.planar import PlanarConfig, planar_cell

    tables = read_scenario_tables(scenario)
    p, path = tables["planar"], tables["path"]
    start = path["start"]
    yaw = float(path.get("start_rpy", (0.0, 0.0, 0.0))[2])
    grasps = [tables["grasp"][s]["pose"][0][3] for s in SIDES]
    return planar_cell(PlanarConfig(
        link_length=float(p["link_m"][0]), link_mass=float(p["link_mass_kg"]),
        base_separation=float(p["base_separation_m"]),
        object_length=float(grasps[1] - grasps[0]), object_mass=float(tables["object"]["mass"]),
        object_pose=(float(start[0]), float(start[1]), yaw),
        seed=int(tables.get("plant", {}).get("seed", 0))))
