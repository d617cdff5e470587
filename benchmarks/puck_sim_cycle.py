"""CPU time of the puck bus path alone on simulated time: µs per 2 ms cycle.

One emulated WAM bus (paced replies, as ``wamcell run`` has them) and the host's driver on a
MemoryBus on a :class:`~wamcell.clock.SimEventLoop`, a candump tap writing the bus to a file
(as the cell logs it), an external stand-in plant set by the pucks: after start-up and
activation, ``--cycles`` control cycles (GET P, seven replies, packed torques, the MODE poll).
Prints the best and median of ``--repeat`` runs in CPU time of this process (less sensitive
than wall time to another process on a shared machine), with the load average, and what the
cycles cost the event loop (independent of load): loop turns, ``call_soon`` callbacks, timers
(``call_at``), futures and tasks, per cycle.

    python benchmarks/puck_sim_cycle.py [--cycles 5000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from daemons.puck import DriverConfig, PuckDriver
from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig
from emulators.wam_puck.plant import InertiaPlant
from wamcell.clock import SimClock, run_sim
from wamcell.links.candump import CandumpWriter
from wamcell.links.memory import MemoryBus
from wamcell.protocols.puck.states import SafetyMode

PERIOD = 0.002


EVENTS = ("_run_once", "call_soon", "call_at", "create_future", "create_task")


def _count(loop: asyncio.AbstractEventLoop, counts: dict[str, int]) -> None:
    """Count calls of the loop's event methods (instance attributes shadow the methods)."""
    for name in EVENTS:
        fn = getattr(loop, name)

        def counted(*a: object, _fn: object = fn, _name: str = name, **k: object) -> object:
            counts[_name] += 1
            return _fn(*a, **k)  # type: ignore[operator]
        setattr(loop, name, counted)


async def _cycles(n: int, log: Path, counts: dict[str, int] | None) -> float:
    clock = SimClock()
    bus = MemoryBus("left")
    writer = CandumpWriter(log, channel="left")
    bus.add_tap(writer.tap)
    plant = InertiaPlant([0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0], [0.05] * 7, [0.1] * 7)
    emu = WamBusEmulator(BusConfig(), bus.attach("pucks"), clock, plant=plant, own_plant=False)
    task = asyncio.create_task(emu.run())
    drv = PuckDriver(bus.attach("host"), clock, DriverConfig())
    try:
        await drv.start()
        t = clock.now()
        while drv.safety_mode != SafetyMode.ACTIVE:
            t = max(t, clock.now()) + PERIOD
            await drv.cycle(np.zeros(7))
            await clock.sleep_until(t)
        tau = np.full(7, 0.1)
        if counts is not None:
            _count(asyncio.get_running_loop(), counts)
        t0 = time.process_time()
        for _ in range(n):
            t = max(t, clock.now()) + PERIOD
            await drv.cycle(tau)
            await clock.sleep_until(t)
        return (time.process_time() - t0) / n
    finally:
        await drv.aclose()
        emu.stop()
        await task
        await writer.aclose()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        runs = [run_sim(_cycles(args.cycles, Path(tmp) / "can.log", None)) * 1e6 for _ in range(args.repeat)]
        counts = dict.fromkeys(EVENTS, 0)
        run_sim(_cycles(args.cycles, Path(tmp) / "can.log", counts))
    print(f"puck cycle CPU µs/2ms: best {min(runs):.1f} median {statistics.median(runs):.1f} "
          f"({args.cycles} cycles x {args.repeat})")
    print("loop per cycle: " + " ".join(f"{k.strip('_')}={v / args.cycles:.2f}" for k, v in counts.items()))
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
