"""The real-time cell's pacer lets the plant fall behind wall time (a loaded machine): what
happens to the plant must still happen at the plant's own time.

Issue 17, "held at activation": in ``realtime_cell --no-sim`` runs whose plant was 70-100 ms
behind wall time at Shift-Activate, the arms fell at activation (peak elbow speed 0.4-0.8 m/s
in the first 0.2 s, ACTIVE ended on VL2 within 0.1-0.3 s): the pacer let an arm go as soon as
its safety puck was ACTIVE on the wall clock, so the plant ran the time it had yet to catch up
with the arm free and its motor pucks torqueless (they take torques only once ACTIVE, from the
host's next frame).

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
    return SimCell(SCENARIO, clock, CellOptions(rest_task=False, pace_replies=False), devices="emulated")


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

