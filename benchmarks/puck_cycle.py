"""The puck control cycle over socketcand, emulator and driver in separate processes.

Starts ``python -m emulators.wam_puck`` serving one bus on an ephemeral loopback port, runs
the driver's start-up sequence over python-can's socketcand client, then ``--seconds`` of
500 Hz cycles paced by :class:`daemons.loop.PeriodicLoop` on a real clock. Prints the loop's
missed/overrun cycles, the driver's incomplete cycles and the request→last-reply latency
percentiles, and the emulator's modelled bus utilisation (from its control port).

    python benchmarks/puck_cycle.py [--seconds 10] [--period 0.002] [--cycle-timeout 0.0018]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass

import numpy as np

from daemons.loop import PeriodicLoop
from daemons.puck import DriverConfig, PuckDriver
from wamcell.clock import RealClock
from wamcell.links.can import open_can


@dataclass
class Emulator:
    process: asyncio.subprocess.Process
    url: str
    control: str


@contextlib.asynccontextmanager
async def emulator(*extra: str) -> AsyncIterator[Emulator]:
    """The emulator as a child process, ready when it printed its ready line."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "emulators.wam_puck", "--serve", "socketcand://127.0.0.1:0/can0", *extra,
        stdout=asyncio.subprocess.PIPE, stdin=asyncio.subprocess.DEVNULL)
    assert proc.stdout is not None
    try:
        line = (await asyncio.wait_for(proc.stdout.readline(), 30)).decode()
        fields = dict(w.split("=", 1) for w in line.split() if "=" in w)
        if "serve" not in fields:
            raise RuntimeError(f"emulator did not get ready: {line!r}")
        yield Emulator(proc, fields["serve"], fields.get("control", ""))
    finally:
        if proc.returncode is None:
            proc.send_signal(signal.SIGINT)
            try:
                await asyncio.wait_for(proc.wait(), 10)
            except TimeoutError:
                proc.kill()
                await proc.wait()


async def control(url: str, request: str) -> dict[str, object]:
    host, port = url.removeprefix("tcp://").rsplit(":", 1)
    reader, writer = await asyncio.open_connection(host, int(port))
    writer.write(request.encode() + b"\n")
    reply: dict[str, object] = json.loads(await reader.readline())
    writer.close()
    await writer.wait_closed()
    return reply


async def measure(seconds: float, period: float, cycle_timeout: float) -> dict[str, object]:
    """Run the whole thing; returns the figures."""
    clock = RealClock()
    async with emulator() as emu:
        link = await open_can(emu.url)
        drv = PuckDriver(link, clock, DriverConfig(probe_window_s=0.005, cycle_timeout_s=cycle_timeout))
        try:
            await drv.start()
            loop = PeriodicLoop(clock, period)
            tau = np.zeros(7)
            n_total = round(seconds / period)
            started = None
            async for tick in loop.ticks():
                await drv.cycle(tau)
                if started is None and drv.active:
                    started = (tick.k, drv.stats.cycles, drv.stats.missed_cycles, len(drv.stats.latencies),
                               loop.missed, loop.overruns)
                if started is not None and tick.k - started[0] >= n_total:
                    break
            assert started is not None
            wire = await control(emu.control, "state")
        finally:
            await drv.aclose()
            await link.aclose()
    lat = np.fromiter(list(drv.stats.latencies)[started[3]:], dtype=np.float64)
    state = wire.get("state", {})
    assert isinstance(state, dict)
    return {
        "seconds": seconds, "period_s": period,
        "cycles": drv.stats.cycles - started[1],
        "loop_missed": loop.missed - started[4], "loop_overruns": loop.overruns - started[5],
        "incomplete_cycles": drv.stats.missed_cycles - started[2],
        "latency_p50_us": float(np.percentile(lat, 50) * 1e6),
        "latency_p99_us": float(np.percentile(lat, 99) * 1e6),
        "latency_max_us": float(lat.max() * 1e6),
        "safety_faults": drv.stats.safety_faults,
        "emulator_wire": state.get("wire"),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--period", type=float, default=0.002)
    p.add_argument("--cycle-timeout", type=float, default=0.0018)
    args = p.parse_args(argv)
    r = asyncio.run(measure(args.seconds, args.period, args.cycle_timeout))
    print(f"puck cycle over socketcand, {r['seconds']:g} s at {1 / args.period:g} Hz, "
          f"emulator and driver in separate processes")
    print(f"  cycles {r['cycles']}, loop missed {r['loop_missed']} (overruns {r['loop_overruns']}), "
          f"incomplete cycles {r['incomplete_cycles']}, safety faults {r['safety_faults']}")
    print(f"  request→last reply: p50 {r['latency_p50_us']:.0f} µs, p99 {r['latency_p99_us']:.0f} µs, "
          f"max {r['latency_max_us']:.0f} µs")
    print(f"  emulator wire model: {r['emulator_wire']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
