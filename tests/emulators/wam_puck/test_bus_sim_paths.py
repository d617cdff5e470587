"""The puck emulator's cheap paths give what its plain paths give, bit for bit.

* Paced replies on an immediate in-memory link go out from loop callbacks and host frames
  are heard by a listener (no sender or receiver task):
  against the sender task (the same emulator behind a link that is not a MemoryCanLink),
  every frame on the bus at the same instant in the same order, with faults that reorder,
  double and drop replies and with the safety puck's broadcasts; unpaced bursts delivered
  without a coroutine per frame against awaited sends, likewise.
* A GET re-applies the motor torques only when a motor's torque follows the plant's state:
  against re-applying on every frame, the same torques reach the external plant at the same
  instants (braking in IDLE, servoing, commanded torque).
* The heard frames of one loop turn set the motor torques once, after the last: against a
  setting per frame, the same last torques at every instant and the same traffic.
* The arm model reads the plant's velocities only when asked: the values of the step the
  counts are of, whichever is asked first.
"""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import pytest
from can_support import PlainLink

from daemons.puck import DriverConfig, PuckDriver
from emulators.wam_puck.arm import ArmModel
from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig, FaultConfig, TimingConfig
from emulators.wam_puck.plant import InertiaPlant
from wamcell.clock import SimClock, run_sim
from wamcell.links.base import CanLink
from wamcell.links.memory import MemoryBus
from wamcell.protocols.frame import CanFrame
from wamcell.transmission import transmission

PERIOD = 0.002
FAULTS = (
    FaultConfig(kind="delay", puck=2, prop=48, value=0.0004, count=6, start_s=0.2),
    FaultConfig(kind="duplicate", puck=6, count=5, start_s=0.3),
    FaultConfig(kind="drop", puck=4, prop=48, count=3, start_s=0.4),
)


class RecordingPlant(InertiaPlant):
    """The stand-in plant, stepped by its owner (the test), recording every torque setting."""

    def __init__(self, clock: SimClock) -> None:
        super().__init__([0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0], [0.05] * 7, [0.1] * 7)
        self.clock = clock
        self.settings: list[tuple[float, bytes]] = []

    def set_joint_torques(self, tau: Any) -> None:
        self.settings.append((self.clock.now(), np.asarray(tau, dtype=np.float64).tobytes()))
        super().set_joint_torques(tau)


def _run(*, plain_link: bool = False, external: bool = False, brake: float = 0.002,
         faults: tuple[FaultConfig, ...] = FAULTS, pace: bool = True) -> dict[str, Any]:
    async def main() -> dict[str, Any]:
        clock = SimClock()
        bus = MemoryBus("wam")
        plant = RecordingPlant(clock) if external else None
        link: CanLink = bus.attach("emu")
        cfg = BusConfig(brake=brake, timing=TimingConfig(pace=pace))
        emu = WamBusEmulator(cfg, PlainLink(link) if plain_link else link, clock, plant=plant,
                             own_plant=False if external else None)
        frames: list[tuple[float, int, bytes, str]] = []
        bus.add_tap(lambda f, who: frames.append((f.timestamp, f.can_id, f.data, who)))
        task = asyncio.create_task(emu.run())

        async def physics() -> None:  # the owner of an external plant steps it
            t = clock.now()
            while plant is not None:
                t += 0.0005
                await clock.sleep_until(t)
                plant.step(0.0005)

        owner = asyncio.create_task(physics())
        drv = PuckDriver(bus.attach("host"), clock, DriverConfig())
        try:
            await drv.start()
            for spec in faults:  # start_s from the end of start-up
                emu.inject(spec)
            t = clock.now()
            for i in range(1200):
                if i == 400:
                    emu.press("idle")      # safety MODE broadcasts, motors leave TORQUE
                if i == 500:
                    emu.press("activate")
                t = max(t, clock.now()) + PERIOD
                await drv.cycle(np.full(7, 0.3 * np.sin(i / 50)))
                await clock.sleep_until(t)
            return {"frames": frames, "stats": dict(emu.stats), "safety": emu.safety.state(),
                    "settings": plant.settings if plant is not None else None,
                    "errors": emu.task_errors(), "tasks": [t.get_name() for t in emu._tasks]}
        finally:
            owner.cancel()
            await drv.aclose()
            emu.stop()
            await task

    return run_sim(main())


def test_paced_replies_from_callbacks_are_the_sender_tasks() -> None:
    fast, plain = _run(), _run(plain_link=True)
    assert fast["stats"]["delayed"] and fast["stats"]["duplicated"] and fast["stats"]["dropped"]
    assert fast["stats"]["broadcasts"] >= 2
    assert fast["frames"] == plain["frames"]
    assert fast["stats"] == plain["stats"] and fast["safety"] == plain["safety"]
    assert fast["errors"] == plain["errors"] == []
    assert not any(name.endswith(("-tx", "-rx")) for name in fast["tasks"])
    assert any(name.endswith("-tx") for name in plain["tasks"])


@pytest.mark.parametrize("plain_link", [False, True])
def test_host_frames_are_handled_on_the_next_loop_turn(plain_link: bool) -> None:
    """The listener keeps the receiver task's timing: a host frame is handled on the loop turn
    after the send (handling it inside the send reorders a simulated instant), and the frames
    of one turn together, in order."""
    async def main() -> list[int]:
        bus = MemoryBus("wam")
        link: CanLink = bus.attach("emu")
        emu = WamBusEmulator(BusConfig(), PlainLink(link) if plain_link else link, SimClock())
        task = asyncio.create_task(emu.run())
        host = bus.attach("host")
        await asyncio.sleep(0.01)
        seen = [emu.stats["host_frames"]]
        for _ in range(3):
            await host.send(CanFrame(0x001, b"\x05"))  # GET STAT of puck 1
        seen.append(emu.stats["host_frames"])
        await asyncio.sleep(0)
        seen.append(emu.stats["host_frames"])
        emu.stop()
        await task
        await host.aclose()
        return seen

    assert run_sim(main()) == [0, 0, 3]


def test_unpaced_bursts_without_coroutines_are_the_awaited_ones() -> None:
    fast, plain = _run(pace=False), _run(plain_link=True, pace=False)
    assert fast["stats"]["duplicated"] and fast["stats"]["dropped"] and fast["stats"]["broadcasts"] >= 2
    assert fast["frames"] == plain["frames"]
    assert fast["stats"] == plain["stats"] and fast["safety"] == plain["safety"]


@pytest.mark.parametrize("brake", [0.0, 0.002])
def test_gets_skip_torques_only_when_no_motor_follows_the_plant(monkeypatch: pytest.MonkeyPatch,
                                                                brake: float) -> None:
    fast = _run(external=True, brake=brake)
    monkeypatch.setattr(ArmModel, "torques_vary", lambda self: True)  # every frame re-applies
    plain = _run(external=True, brake=brake)
    assert len(fast["settings"]) > 1000
    assert fast["settings"] == plain["settings"]
    assert fast["frames"] == plain["frames"]


def test_paced_replies_to_a_closed_link_end_the_run_quietly() -> None:
    async def main() -> list[BaseException]:
        bus = MemoryBus("wam")
        link = bus.attach("emu")
        emu = WamBusEmulator(BusConfig(), link, SimClock())
        host = bus.attach("host")
        loop = asyncio.get_running_loop()
        errors: list[object] = []
        loop.set_exception_handler(lambda lp, ctx: errors.append(ctx))
        task = asyncio.create_task(emu.run())
        await asyncio.sleep(0.01)
        await host.send(CanFrame(0x001, b"\x05"))  # GET STAT of puck 1: a reply is queued
        await asyncio.sleep(0)
        await link.aclose()                           # before the reply's modelled time
        await asyncio.wait_for(task, 1.0)             # the run ends with its link
        await host.aclose()
        assert errors == []
        return emu.task_errors()

    assert run_sim(main()) == []


def _handle_each(self: WamBusEmulator) -> None:
    """The heard frames of a turn with the torques set per frame (the form the batch replaced)."""
    frames = self._heard_frames
    while frames and self._paced_link is not None:
        self.on_frame(frames[0])
        frames.popleft()


def _last_per_instant(settings: list[tuple[float, bytes]]) -> dict[float, bytes]:
    return dict(settings)  # later settings of an instant replace earlier ones


@pytest.mark.parametrize("brake", [0.0, 0.002])
def test_a_turns_torques_are_set_once_as_the_last_of_per_frame_settings(monkeypatch: pytest.MonkeyPatch,
                                                                        brake: float) -> None:
    fast = _run(external=True, brake=brake)
    monkeypatch.setattr(WamBusEmulator, "_handle_heard", _handle_each)
    plain = _run(external=True, brake=brake)
    assert fast["frames"] == plain["frames"]  # positions included: the plant moved alike
    assert _last_per_instant(fast["settings"]) == _last_per_instant(plain["settings"])
    assert len(fast["settings"]) < 0.7 * len(plain["settings"])  # a cycle's two torque frames: one
    assert fast["stats"] == plain["stats"] and fast["safety"] == plain["safety"]


def test_velocities_read_when_asked_are_the_steps_the_counts_are_of() -> None:
    tr = transmission("wam7w")
    plant = InertiaPlant([0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0], [0.05] * 7, [0.1] * 7)
    arm = ArmModel(plant, tr, own_plant=False, dt=0.0005)
    rng = np.random.default_rng(9)
    for i in range(300):
        plant.set_joint_torques(rng.normal(size=7))
        plant.step(0.0005)
        arm.advance((i // 2) * 0.0005)  # pairs of one instant: its owner stepped the plant between
        first_counts = bool(i % 2)
        c = arm.motor_counts() if first_counts else None
        v = arm.motor_velocities()
        c = arm.motor_counts() if c is None else c
        assert c.tobytes() == tr.motor_counts(plant.joint_positions()).tobytes()
        assert v.tobytes() == (tr.j2pp @ plant.joint_velocities()).tobytes()
        assert arm.motor_velocities() is v and arm.motor_counts() is c  # cached within the step
