"""``python -m emulators.cell_server --scenario insertion``: the emulated cell as a server.

Runs the plant of a scenario with its grasp operator, both WAM puck buses (socketcand on
127.0.0.1) and both Galil 1816s (TCP on 127.0.0.1), in real time, for arm daemons in other
processes. Prints one ready line, ``READY {json}``, with the URLs and each arm's joint angles
as its encoders read them (what the daemon's definePosition must be told, 3.1.3); writes the
plant's ground truth to ``--truth`` (MCAP, channel ``/cell/truth``) every period; stops cleanly
on SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
import time
from pathlib import Path

from emulators.cell import SIDES, CellOptions, SimCell
from wamcell.clock import RealClock
from wamcell.errors import WamcellError
from wamcell.telemetry import CELL_TRUTH, TelemetryWriter


async def serve(scenario: Path, truth: Path | None, period_s: float, log_dir: Path | None) -> None:
    clock = RealClock(spin_s=0.0)
    # in real time a resting arm is put back every 2 ms, not every substep: it leaves the CPU
    # to the devices while the rails home
    cell = SimCell(scenario, clock, CellOptions(rest_period_s=0.002), devices="emulated",
                   log_dir=log_dir)
    home = {s: [round(float(x), 9) for x in cell.plant.joint_positions(i)] for i, s in enumerate(SIDES)}
    await cell.start()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    tel = None
    if truth is not None:
        tel = TelemetryWriter(truth, epoch_ns=time.time_ns() - round(clock.now() * 1e9))
        tel.channel("/cell/truth", CELL_TRUTH)
    try:
        urls = await cell.serve()
        print("READY " + json.dumps({**urls, "home": home}), flush=True)
        t = clock.now()
        while not stop.is_set():
            if tel is not None:
                rec = cell.truth_record()
                tel.write("/cell/truth", rec["t"], rec)
            t += period_s
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), max(0.0, t - clock.now()))
    finally:
        await cell.stop()
        if tel is not None:
            tel.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m emulators.cell_server", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, required=True, help="scenario .toml file")
    ap.add_argument("--truth", type=Path, help="write the ground truth here (MCAP)")
    ap.add_argument("--period", type=float, default=0.002, help="truth sample period, s")
    ap.add_argument("--log-dir", type=Path, help="candump logs of both buses here")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        asyncio.run(serve(args.scenario, args.truth, args.period, args.log_dir))
    except WamcellError as e:
        print(f"cell_server: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
