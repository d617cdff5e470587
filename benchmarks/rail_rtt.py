"""PA -> TPX round trip of the rail driver over TCP at 500 Hz (thesis A.1.2's per-cycle line).

The emulator runs as its own process (``python -m emulators.galil1816 --listen
tcp://127.0.0.1:0``), as in the lab; this process drives it with :class:`RailDriver` in PT
mode, one ``TPX;PA n`` line every 2 ms (paced by ``RealClock``: sleep, then a short spin),
and prints the round trip -- write of the line to the parsed position -- as p50 / p99 / max
in µs, and how many cycles missed their 2 ms slot. Run from the repository root::

    PYTHONPATH=$PWD python benchmarks/rail_rtt.py [--seconds 10] [--runs 3] [--period 0.002]
                                                  [--in-process]

``--in-process`` serves the emulator from this process's own event loop instead (the same
TCP path without the second process: shows what the wake-up of another process costs).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import sys
import time

from daemons.rail import RailConfig, RailDriver
from wamcell.clock import RealClock


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


async def start_emulator() -> tuple[asyncio.subprocess.Process, str]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "emulators.galil1816", "--listen", "tcp://127.0.0.1:0",
        stdout=asyncio.subprocess.PIPE)
    assert proc.stdout is not None
    line = (await asyncio.wait_for(proc.stdout.readline(), 30)).decode()
    url = next(w.split("=", 1)[1] for w in line.split() if w.startswith("listen="))
    return proc, url


async def one_run(url: str, seconds: float, period: float) -> tuple[list[float], int]:
    clock = RealClock()
    driver = RailDriver(RailConfig(url=url, cycle_timeout_s=0.1), clock=clock)
    await driver.connect()
    rtts: list[float] = []
    late = 0
    try:
        await driver.cycle(0)  # enters PT mode
        n = round(seconds / period)
        t0 = clock.now() + period
        for k in range(n):
            release = t0 + k * period
            await clock.sleep_until(release)
            if clock.now() - release > period:
                late += 1
            target = round(20_000 * math.sin(2 * math.pi * 0.5 * k * period))
            start = time.perf_counter_ns()
            await driver.cycle(target)
            rtts.append((time.perf_counter_ns() - start) / 1000)
    finally:
        await driver.safe_stop()
        await driver.aclose()
    return rtts, late


async def report(url: str, args: argparse.Namespace) -> None:
    p50s, p99s = [], []
    for run in range(args.runs):
        rtts, late = await one_run(url, args.seconds, args.period)
        p50, p99 = percentile(rtts, 0.5), percentile(rtts, 0.99)
        p50s.append(p50)
        p99s.append(p99)
        print(f"run {run + 1}: {len(rtts)} cycles at {1 / args.period:.0f} Hz: PA->TPX round trip "
              f"p50 {p50:.0f} us, p99 {p99:.0f} us, max {max(rtts):.0f} us; {late} late releases")
    print(f"median of {args.runs} runs: p50 {statistics.median(p50s):.0f} us, "
          f"p99 {statistics.median(p99s):.0f} us")


async def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--period", type=float, default=0.002)
    p.add_argument("--in-process", action="store_true")
    args = p.parse_args(argv)
    if args.in_process:
        from emulators.galil1816.device import Galil1816
        from emulators.galil1816.transport import TcpServer

        device = Galil1816(RealClock(spin_s=0.0))
        servo = asyncio.create_task(device.run())
        server = TcpServer(device)
        await server.start()
        try:
            await report(server.url, args)
        finally:
            await server.aclose()
            servo.cancel()
            await asyncio.gather(servo, return_exceptions=True)
        return 0
    proc, url = await start_emulator()
    try:
        await report(url, args)
    finally:
        proc.terminate()
        await proc.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(asyncio.run(main()))
