"""``python -m emulators.cell_server --scenario scenarios/insertion.toml``: the emulated cell as
one process, in real time, for two arm daemons in processes of their own.

The plant and its grasp operator are :class:`emulators.cell.SimCell`'s (the scenario's
reality, the pre-grasp start, a hand closing once its arm rests at its grasp pose), stepped on
the wall clock. Around it, on 127.0.0.1 with ephemeral ports:

* per arm, the WAM puck emulator (:class:`~emulators.wam_puck.bus.WamBusEmulator`) on the
  plant's joints (``emulators.plant.ports.ArmPort``), its bus served with the socketcand
  protocol (:class:`~wamcell.links.SocketcandServer`);
* per rail, the Galil 1816 emulator on the plant's sled (``RailPort``), served over TCP.

It prints one ready line once everything listens (signal handlers are installed first)::

    cell_server ready left.can=socketcand://127.0.0.1:41001/can0 left.galil=tcp://127.0.0.1:41002
      right.can=... right.galil=... left.home=q1,...,q7 right.home=... t0=12345.678

``*.home`` is where each arm's joints read at start-up (true angles plus the encoder zero error
of 3.1.3: what the operator believes, to ``definePosition`` at), rad; ``t0`` the cell's start
on ``time.monotonic``. Then a status line every ``--status-period`` s (``cell t=... grasped=...``)
and, with ``--truth FILE``, the plant's ground truth every ``--truth-period`` s into an MCAP
file (:mod:`emulators.cell_truth`, the report's ``/cell/truth`` channel). SIGINT/SIGTERM stop
it cleanly (exit 0); a bad scenario exits 2.

CPU (two cores for the cell and two daemons): the clock never spins (``RealClock(spin_s=0)``),
the loop is asyncio's own (measured here: an idle cell takes 26 % of a core on it, 65 % on
uvloop, whose millisecond timers wake the 1 kHz servo tasks early so they spin through the
loop; ``--uvloop`` to compare), and the puck emulators' reply pacing is off by default --
pacing replies to the modelled bus time needs timer precision a shared core does not give
(the wire model still computes its times). ``--pace`` turns it on.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from emulators.cell import SIDES, SimCell
from emulators.cell_truth import TruthWriter
from emulators.galil1816.device import EmulatorConfig, Galil1816
from emulators.galil1816.transport import TcpServer
from emulators.plant.ports import ArmPort, RailPort
from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig, TimingConfig
from wamcell.clock import RealClock
from wamcell.errors import WamcellError
from wamcell.links.socketcand_server import SocketcandServer

EXIT_CONFIG = 2


@dataclass(frozen=True)
class Options:
    scenario: str
    truth: str = ""
    truth_period_s: float = 0.004
    status_period_s: float = 1.0
    pace: bool = False
    uvloop: bool = False
    rt_priority: int = 0


class CellServer:
    """The cell of ``opts.scenario`` with its devices served on sockets (see module doc)."""

    def __init__(self, opts: Options) -> None:
        self.opts = opts
        self.clock = RealClock(spin_s=0.0)
        self.cell = SimCell(opts.scenario, self.clock)
        self.can: dict[str, SocketcandServer] = {}
        self.galil: dict[str, tuple[Galil1816, TcpServer]] = {}
        self.truth: TruthWriter | None = None
        self.t0 = 0.0
        self._tasks: list[asyncio.Task[None]] = []
        self._cpu = (time.monotonic(), time.process_time())
        self._lag = 0.0  # the event loop's worst lateness since the last status line, s
        self._said = dict.fromkeys(SIDES, 0)  # safety transitions already printed

    async def start(self) -> None:
        cell = self.cell
        for i, side in enumerate(SIDES):
            server = SocketcandServer(channel="can0")
            await server.start()
            self.can[side] = server
            cfg = BusConfig(name=side, initial_q=cell.config_q0(i), seed=i,
                            timing=TimingConfig(pace=self.opts.pace))
            cell.buses[side] = WamBusEmulator(cfg, server.attach("pucks"), self.clock,
                                              plant=ArmPort(cell.plant, i), own_plant=False)
            device = Galil1816(self.clock, EmulatorConfig(), rail=RailPort(cell.plant, i))
            tcp = TcpServer(device)
            await tcp.start()
            self.galil[side] = (device, tcp)
        self.t0 = self.clock.now()
        await cell.start(direct_rails=False)
        self._tasks = [asyncio.ensure_future(d.run()) for d, _ in self.galil.values()]
        self._tasks.append(asyncio.ensure_future(self._watch_lag()))
        if self.opts.truth:
            self.truth = TruthWriter(self.opts.truth, epoch_ns=time.time_ns() - time.monotonic_ns())
            self._tasks.append(asyncio.ensure_future(self._record_truth()))

    def ready_line(self) -> str:
        words = ["cell_server ready"]
        for side in SIDES:
            words += [f"{side}.can={self.can[side].url}", f"{side}.galil={self.galil[side][1].url}"]
        for i, side in enumerate(SIDES):
            home = self.cell.plant.joint_positions(i)
            words.append(f"{side}.home=" + ",".join(repr(float(x)) for x in home))
        words.append(f"t0={self.t0!r}")
        return " ".join(words)

    def status_line(self) -> str:
        rec = self.cell.truth_record()
        grasped = ",".join(s for s in SIDES if s in self.cell.grasped_at) or "none"
        rails = " ".join(f"{s}.rail={self.cell.plant.rail_position(i):.3f}m" for i, s in enumerate(SIDES))
        hosts = " ".join(f"{s}.clients={self.can[s].clients}+{self.galil[s][1].clients}" for s in SIDES)
        wall, cpu = time.monotonic(), time.process_time()
        load = (cpu - self._cpu[1]) / max(wall - self._cpu[0], 1e-9)
        self._cpu = (wall, cpu)
        lag, self._lag = self._lag, 0.0
        return (f"cell t={rec['t'] - self.t0:.1f}s grasped={grasped} contact={rec['contact_force']:.1f}N "
                f"{rails} {hosts} cpu={load:.0%} lag={lag * 1e3:.1f}ms")

    def safety_lines(self) -> list[str]:
        """New safety-puck transitions (``cell safety left IDLE: heartbeat: ...``), once each."""
        out = []
        for side, bus in self.cell.buses.items():
            moves = bus.safety.transitions
            for t, mode, reason in moves[self._said[side]:]:
                out.append(f"cell safety {side} {mode} at t={t - self.t0:.3f}s: {reason}")
            self._said[side] = len(moves)
        return out

    async def _watch_lag(self) -> None:
        """How late a 5 ms timer fires: the loop's responsiveness (replies wait as long)."""
        loop = asyncio.get_running_loop()
        while True:
            t = loop.time()
            await asyncio.sleep(0.005)
            self._lag = max(self._lag, loop.time() - t - 0.005)

    async def _record_truth(self) -> None:
        assert self.truth is not None
        t = self.clock.now()
        while True:
            t += self.opts.truth_period_s
            await self.clock.sleep_until(t)
            self.truth.write(self.cell.truth_record())

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await self.cell.stop()
        for server in self.can.values():
            await server.aclose()
        for _, tcp in self.galil.values():
            await tcp.aclose()
        if self.truth is not None:
            self.truth.close()


async def run(opts: Options) -> int:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    server = CellServer(opts)
    try:
        await server.start()
        _say(server.ready_line())
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), opts.status_period_s)
            for line in server.safety_lines():
                _say(line)
            _say(server.status_line())
    finally:
        await server.stop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    return 0


def _say(line: str) -> None:
    """A line to stdout; a reader that went away does not stop the cell."""
    with contextlib.suppress(BrokenPipeError, ValueError):
        print(line, flush=True)


def parse(argv: list[str]) -> Options:
    ap = argparse.ArgumentParser(prog="python -m emulators.cell_server", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True, help="scenario file (scenarios/NAME.toml)")
    ap.add_argument("--truth", default="", help="write the plant's ground truth to this MCAP file")
    ap.add_argument("--truth-period", type=float, default=0.004, help="s between truth records")
    ap.add_argument("--status-period", type=float, default=1.0, help="s between status lines")
    ap.add_argument("--pace", action="store_true", help="pace puck replies to the modelled bus time")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="run under SCHED_FIFO at priority N (needs CAP_SYS_NICE)")
    ap.add_argument("--uvloop", action="store_true",
                    help="run on uvloop (its millisecond timers wake sub-ms sleepers early: the "
                         "servo and plant tasks then spin through the loop, ~2.5x the CPU)")
    ns = ap.parse_args(argv)
    if not (ns.truth_period > 0 and ns.status_period > 0):
        ap.error("periods must be > 0")
    if not 0 <= ns.rt_priority <= 99:
        ap.error("--rt-priority: 0 (off) or 1..99")
    return Options(ns.scenario, ns.truth, ns.truth_period, ns.status_period, ns.pace, ns.uvloop,
                   ns.rt_priority)


def main(argv: list[str] | None = None) -> int:
    opts = parse(sys.argv[1:] if argv is None else argv)
    if not Path(opts.scenario).is_file():
        print(f"cell_server: no scenario file {opts.scenario}", file=sys.stderr)
        return EXIT_CONFIG
    if opts.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(opts.rt_priority))
        except OSError as e:
            print(f"cell_server: --rt-priority {opts.rt_priority}: {e}", file=sys.stderr)
            return EXIT_CONFIG
    factory = None
    if opts.uvloop:
        with contextlib.suppress(ImportError):
            import uvloop

            factory = uvloop.new_event_loop
    try:
        with asyncio.Runner(loop_factory=factory) as runner:
            return runner.run(run(opts))
    except WamcellError as e:
        print(f"cell_server: {e}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    raise SystemExit(main())
