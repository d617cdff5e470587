"""Plant speed: simulated seconds per wall second for the two-arm cell (goal >= 5, one core).

The cell of experiment 1: two WAMs on their rails holding the object (rigid grasps, both hand
constraints active), typical joint and rail friction, torque saturation, the corner in the
scene (evaluated every substep), the default substep (0.5 ms). Joint torques change at 500 Hz
(gravity compensation from the encoder readings, as a controller would send), the plant steps
in 2 ms chunks. Each figure is the median of 3 runs of ``SIM_S`` simulated seconds.

A second figure runs the same load on simulated time (``SimEventLoop``) with the plant task at
1 kHz and the 500 Hz writer going through the device ports, i.e. with asyncio's overhead.

    python benchmarks/plant_realtime_factor.py [SIM_S [SUBSTEP_S]]
"""

from __future__ import annotations

import asyncio
import statistics
import sys
import time

from controller.model import wam7
from emulators.plant.config import (
    TYPICAL_RAIL,
    TYPICAL_WAM_JOINTS,
    ArmSetup,
    CornerConfig,
    PlantConfig,
)
from emulators.plant.plant import Plant
from emulators.plant.ports import ports, run_plant
from emulators.plant.wam_cell import EXPERIMENT_1_OBJECT, wam_cell
from wamcell.clock import SimClock, run_sim

RUNS = 3
CONTROL_PERIOD = 0.002


def _cell(substep: float) -> Plant:
    arm = ArmSetup(joints=TYPICAL_WAM_JOINTS, rail=TYPICAL_RAIL)
    cfg = PlantConfig(substep=substep, object=EXPERIMENT_1_OBJECT, left=arm, right=arm,
                      corner=CornerConfig())
    return wam_cell(cfg, grasped=True)


def _direct(sim_s: float, substep: float) -> float:
    plant, wam = _cell(substep), wam7()
    steps = round(sim_s / CONTROL_PERIOD)
    t0 = time.perf_counter()
    for _ in range(steps):
        for arm in (0, 1):
            plant.set_joint_torques(arm, wam.gravity(plant.joint_positions(arm)))
        plant.step(CONTROL_PERIOD)
    return sim_s / (time.perf_counter() - t0)


def _on_sim_loop(sim_s: float, substep: float) -> float:
    plant, wam = _cell(substep), wam7()
    arms = [a for a, _ in ports(plant).values()]

    async def main() -> None:
        clock = SimClock()
        started = asyncio.Event()
        task = asyncio.create_task(run_plant(plant, clock, 0.001, started))
        await started.wait()
        t = clock.now()
        for _ in range(round(sim_s / CONTROL_PERIOD)):
            for arm in arms:
                arm.set_joint_torques(wam.gravity(arm.joint_positions()))
            t += CONTROL_PERIOD
            await clock.sleep_until(t)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)

    t0 = time.perf_counter()
    run_sim(main())
    return sim_s / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    sim_s = float(args[0]) if args else 4.0
    substep = float(args[1]) if len(args) > 1 else PlantConfig().substep
    plant = _cell(substep)
    direct = statistics.median(_direct(sim_s, substep) for _ in range(RUNS))
    looped = statistics.median(_on_sim_loop(sim_s, substep) for _ in range(RUNS))
    print(f"cell: 2 WAMs + rails + object (2 rigid grasps) + corner, substep "
          f"{plant.substep * 1e3:.2f} ms, nq={plant.q.size}, nv={plant.v.size}")
    print(f"wall time per substep: {plant.substep / direct * 1e6:.1f} us (direct stepping)")
    print(f"on SimEventLoop (1 kHz plant task, 500 Hz port writer): realtime_factor_loop={looped:.1f}")
    print(f"realtime_factor={direct:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
