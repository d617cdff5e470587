"""CPU time of one rail's Galil path alone on simulated time: µs per 2 ms cycle.

One emulated DMC-1816 on an external stand-in sled (the device samples it at TM as loop
callbacks, as it samples the plant's in ``wamcell run``), served on an in-memory stream pair
(:func:`emulators.galil1816.transport.serve`), and the host's :class:`RailDriver` in PT mode
on the other end: after connecting, ``PT 1`` and a first move, ``--cycles`` control cycles
of one ``TPX;PA n`` line every 2 ms (the target a sine of 400 counts at 2 rad/s, so the sled
tracks a moving target and comes back to the same counts, as in the insertion, where about 4
lines in 5 repeat one already sent). Prints the best and median of
``--repeat`` runs in CPU time of this process (less sensitive than wall time to another
process on a shared machine), with the load average, and a checksum of the positions read
(the same before and after a speed-up that keeps results identical).

    python benchmarks/galil_sim_cycle.py [--cycles 5000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import statistics
import time

from daemons.rail import RailConfig, RailDriver
from emulators.galil1816.device import Galil1816
from emulators.galil1816.sled import Sled, SledParams
from emulators.galil1816.transport import serve
from wamcell.clock import SimClock, run_sim
from wamcell.links.memory import memory_stream_pair

PERIOD = 0.002


class _SteppedSled:
    """The stand-in sled as external physics: it steps one TM each time the servo sets its
    force (once per sample, at its end)."""

    def __init__(self, dt: float) -> None:
        self.sled, self.dt = Sled(SledParams(), x0=1.0), dt

    def position(self) -> float:
        return self.sled.position()

    def velocity(self) -> float:
        return self.sled.velocity()

    def set_force(self, force: float) -> None:
        self.sled.set_force(force)
        self.sled.step(self.dt)


async def _cycles(n: int) -> tuple[float, int]:
    clock = SimClock()
    device = Galil1816(clock, rail=_SteppedSled(0.001))  # type: ignore[arg-type]
    device_end, host_end = memory_stream_pair("galil-bench")

    async def opener() -> object:
        return host_end

    tasks = [asyncio.ensure_future(device.run()), asyncio.ensure_future(serve(device, device_end))]
    driver = RailDriver(RailConfig(url="memory://", serial=False), clock=clock,
                        opener=opener)  # type: ignore[arg-type]
    await driver.connect()
    await driver.command("PT 1")
    driver.tracking = True
    start_counts = await driver.cycle(0)
    t = clock.now()
    checksum = start_counts
    cpu0 = time.process_time()
    for k in range(n):
        t += PERIOD
        await clock.sleep_until(t)
        target = start_counts + round(400 * math.sin(k * PERIOD * 2.0))
        checksum += await driver.cycle(target)
    cpu = time.process_time() - cpu0
    await driver.aclose()
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return cpu / n * 1e6, checksum


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    runs = [run_sim(_cycles(args.cycles)) for _ in range(args.repeat)]
    us = [r[0] for r in runs]
    sums = {r[1] for r in runs}
    print(f"galil path per 2 ms cycle (CPU, one rail: 2 samples + TPX;PA): best {min(us):.1f} µs, "
          f"median {statistics.median(us):.1f} µs over {args.repeat} x {args.cycles} cycles; "
          f"checksum {sorted(sums)}; load {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
