"""The real-time cell's pacer lets the plant fall behind wall time (a loaded machine): what
happens to the plant must still happen at the plant's own time.

Issue 17, "held at activation": in ``realtime_cell --no-sim`` runs whose plant was 70-100 ms
behind wall time at Shift-Activate, the arms fell at activation (peak elbow speed 0.4-0.8 m/s
in the first 0.2 s, ACTIVE ended on VL2 within 0.1-0.3 s): the pacer let an arm go as soon as
its safety puck was ACTIVE on the wall clock, so the plant ran the time it had yet to catch up
with the arm free and its motor pucks torqueless (they take torques only once ACTIVE, from the
host's next frame). And the rails' Galil servos, sampled on the wall clock, read the sled and
set its force at different plant times while the plant caught up, at irregular periods of
plant time: the sleds moved the arms' bases.

Deterministic: a clock the test moves by hand, the pacer's slices unbounded (or one substep)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np

from emulators.cell import CellOptions, SimCell
from emulators.cell_server import Pacer

SCENARIO = Path(__file__).parents[2] / "scenarios" / "insertion.toml"


class HandClock:
    """``now()`` where the test puts it, s."""

    def __init__(self, t: float) -> None:
        self.t = t

    def now(self) -> float:
        return self.t


def _cell(clock: HandClock) -> SimCell:
    return SimCell(SCENARIO, clock, CellOptions(rest_task=False, galil_task=False, pace_replies=False),
                   devices="emulated")


def test_an_arm_activated_ahead_of_a_lagging_plant_rests_until_the_plant_gets_there() -> None:
    """Shift-Activate 100 ms ahead of the plant: the arm rests through those 100 ms of plant
    time (as it would have on a plant keeping up) and is let go at the activation's instant --
    not 100 ms early, when it fell 0.17 rad at 3.2 rad/s on joint 4 by the time the plant got
    there."""

    async def main() -> None:
        clock = HandClock(100.0)
        cell = _cell(clock)
        pacer = Pacer(cell, clock, slice_s=1e9, port_steps=2)
        pacer.attach()
        clock.t += 0.1
        pacer.run_slice()  # the plant keeps up while both arms rest
        plant, q0 = cell.plant, np.array(cell.config_q0(0))
        rest_v = np.abs(plant.joint_velocities(0)).max()  # one substep from rest (the hold is before it)
        assert plant.time == 0.1 and 0.0 < rest_v < 0.01

        clock.t += 0.1  # wall time goes on; the plant has not run these 100 ms yet
        bus = cell.buses["left"]
        assert bus.press("idle") and bus.press("activate")
        pacer.run_slice()  # the plant catches up with the activation
        assert abs(plant.time - 0.2) < 1e-9
        # rested up to its Shift-Activate: one substep from rest, as before it
        assert np.abs(plant.joint_velocities(0)).max() < 2 * rest_v
        assert np.abs(plant.true_joint_positions(0) - q0).max() < 1e-5
        assert pacer.resting  # the right arm was never activated: it still rests

        clock.t += 0.02  # from the activation on the arm is the plant's to move
        pacer.run_slice()
        assert np.abs(plant.true_joint_positions(0) - q0).max() > 1e-4

    asyncio.run(main())


def test_an_arm_activated_behind_the_plant_is_let_go_at_once() -> None:
    """The plant already past the Shift-Activate (it keeps up): released at the next substep,
    as before."""

    async def main() -> None:
        clock = HandClock(50.0)
        cell = _cell(clock)
        pacer = Pacer(cell, clock, slice_s=1e9, port_steps=2)
        pacer.attach()
        clock.t += 0.05
        pacer.run_slice()
        bus = cell.buses["left"]
        assert bus.press("idle") and bus.press("activate")
        rest_v = np.abs(cell.plant.joint_velocities(0)).max()
        clock.t += 0.001
        pacer.run_slice()  # two substeps: the arm is free from the first
        assert np.abs(cell.plant.joint_velocities(0)).max() > 1.5 * rest_v

    asyncio.run(main())


def test_the_rail_servo_samples_on_plant_time_while_the_plant_catches_up() -> None:
    """The Galils' servo samples, taken by the pacer: with the plant 50 ms behind and a device
    port's sync between the pacer's one-substep slices (a puck request may step the plant two
    substeps), every sample reads the sled and sets its force at one plant instant, TM apart
    on the plant's time -- as on simulated time. (Sampled on the wall clock instead, a sample
    read the sled, a sync stepped the plant on, and the force came a millisecond late, at a
    period of anything from 0 to several ms of plant time: the rails moved the arms' bases.)"""

    async def main() -> list[tuple[str, float]]:
        clock = HandClock(10.0)
        cell = _cell(clock)
        pacer = Pacer(cell, clock, slice_s=0.0, port_steps=2)  # one substep per slice
        pacer.attach()
        clock.t += 0.01
        while pacer.due():  # both arms rest until here (a port cannot step the plant then)
            pacer.run_slice()
        for bus in cell.buses.values():  # no arm rests: a port's sync may step the plant
            assert bus.press("idle") and bus.press("activate")
        clock.t += 0.0005
        pacer.run_slice()
        assert not pacer.resting
        plant, galil = cell.plant, cell.galils["left"]
        assert galil.run_command("SH") is not None  # the servo on: each sample sets a force
        seen: list[tuple[str, float]] = []
        port = galil.rail
        position, set_force = port.position, port.set_force

        def read() -> float:
            x = position()
            seen.append(("x", plant.time))
            return x

        def force(f: float) -> None:
            set_force(f)
            seen.append(("f", plant.time))

        port.position = read  # type: ignore[method-assign]
        port.set_force = force  # type: ignore[method-assign]
        clock.t += 0.05
        while pacer.due():
            plant.sync()  # a device port's read, between the pacer's slices
            pacer.run_slice()
        return seen

    seen = asyncio.run(main())
    reads = [t for what, t in seen if what == "x"]
    sets = [t for what, t in seen if what == "f"]
    assert len(reads) == len(sets) >= 49
    assert reads == sets  # each force at its reading's instant
    assert np.allclose(np.diff(reads), 0.001, rtol=0, atol=1e-12)  # TM of plant time apart


def test_sample_until_takes_the_samples_due_each_at_its_time() -> None:
    """:meth:`Galil1816.sample_until`: the samples due by ``t`` (one due exactly at ``t``
    included), TM apart from :meth:`Galil1816.follow`'s start, none twice."""
    clock = HandClock(5.0)
    galil = _cell(clock).galils["right"]
    galil.follow(5.0)
    assert galil.sample_until(4.9999) == 0
    assert galil.sample_until(5.0035) == 4 and galil.samples == 4  # 5.000 .. 5.003
    assert abs(galil.next_sample_at - 5.004) < 1e-12
    assert galil.sample_until(5.0035) == 0
    assert galil.sample_until(5.004) == 1
