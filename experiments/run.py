"""``wamcell run [SCENARIO ...]``: run thesis experiments on the emulated cell and report them.

With ``--sim`` (the default here) everything runs in this process on simulated time: the
emulated cell (plant, grasp operator, devices) and both arm daemons, the daemons' ring in
memory -- bit-identical on every run, faster than real time. ``--realtime`` starts the
emulated cell and the two arm daemons as separate processes that meet over sockets
(:mod:`experiments.realtime`).

This module is the composition root of the emulated cell: it lives in the experiment room
(``experiments/``), above both ``daemons`` and ``emulators``, and imports both by ordinary typed
imports. The arm daemons themselves never see emulator code; they get ports.

For each scenario ``--out DIR/NAME`` receives ``telemetry.mcap`` (per-cycle records of both
arms and the plant's ground truth), the PNG plots of :mod:`experiments.report` and
``summary.json``. With no scenario it runs the insertion with variable and with constant
stiffness and prints the two side by side (the README's main command).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

# Only what ``wamcell run --help`` needs is imported here; the cell, the daemons, numpy and
# pinocchio are imported where a run needs them (``--help`` stays well under 0.3 s).
if TYPE_CHECKING:
    from daemons.arm.daemon import ArmDaemon, Result
    from daemons.arm.ports import Pucks, Rail
    from daemons.telemetry import TelemetryWriter
    from emulators.cell import SimCell
    from experiments import view
    from experiments.outcome import Outcome
    from experiments.progress import Progress
    from wamcell.clock import SimClock
    from wamcell.scenario import Scenario

DEFAULT_PAIR = ("insertion", "insertion-constant")
#: a run is stopped this long after the scenario's planned duration, s of run time
RUN_MARGIN_S = 30.0
SIDES = (("left", "right"), ("right", "left"))
#: an observer of the sim run, called at the telemetry rate with the cell and the arm daemons
Observer = Callable[[Any, Sequence["ArmDaemon"]], None]


def _parts(cell: SimCell, side: str, clock: SimClock, scenario: Scenario) -> tuple[Pucks, Rail]:
    """The arm's pucks and rail: the real drivers on the emulated bus and Galil, or the
    plant directly (``--devices direct``)."""
    from daemons.arm.assembly import drivers
    from daemons.puck.config import DriverConfig
    from daemons.rail.config import RailConfig
    from wamcell.links.base import ByteStream

    if cell.devices == "direct":
        return cell.pucks[side], cell.rails[side]
    i = [s for s, _ in SIDES].index(side)
    # definePosition at where the arm really is, as the operator believes it: the plant's
    # encoder reading includes the joint zero error of 3.1.3
    home = tuple(float(x) for x in cell.plant.joint_positions(i))
    stream = cell.galil_streams[side]

    async def opener() -> ByteStream:
        return stream

    # the Galil's stream is handed over in memory: the URL only names it in log lines
    rail = RailConfig.from_scenario(scenario.rail, f"memory://galil-{side}", side, serial=False)
    parts = drivers(cell.can_links[side], clock, pucks=DriverConfig(home=home), rail=rail,
                    rail_opener=opener)
    return parts.pucks, parts.rail


async def _sim_cell(scenario: Scenario, tel: TelemetryWriter, progress: Progress, *,
                    out: Path, devices: str, observers: Sequence[Observer] = ()) -> tuple[Result, ...]:
    import asyncio

    from daemons.arm.assembly import arm_daemon
    from daemons.arm.ring import make_ring_port
    from daemons.telemetry import CELL_TRUTH
    from emulators.cell import SimCell
    from shm_ring.config import RingConfig
    from shm_ring.memory import MemoryRing as ShmMemoryRing
    from wamcell.clock import SimClock, every

    clock = SimClock()
    cell = SimCell(scenario, clock, devices=devices, log_dir=out)
    await cell.start()
    memory = ShmMemoryRing()
    rings = [make_ring_port(RingConfig(node_id=i, nodes=(0, 1), transport="memory",
                                       period_s=scenario.period_s, heartbeat_s=scenario.period_s),
                            clock, side=side, peer_side=other, memory=memory)
             for i, (side, other) in enumerate(SIDES)]
    for ring in rings:
        await ring.open()
    tel.channel("/cell/truth", CELL_TRUTH)
    arms = []
    for i, (side, _) in enumerate(SIDES):
        pucks, rail = _parts(cell, side, clock, scenario)
        arms.append(arm_daemon(scenario, side, clock=clock, pucks=pucks, rail=rail, ring=rings[i],
                               leader=side == "left", even=True, telemetry=tel))

    t_watch = clock.now()

    def record() -> float:
        """The truth record, the observers and the progress line; the next record's time."""
        nonlocal t_watch
        rec = cell.truth_record()
        tel.write("/cell/truth", rec["t"], rec)
        for observe in observers:
            observe(cell, arms)
        if progress.due(rec["t"]):  # the line is built only when it is shown
            states = " ".join(f"{a.side}={a.status.state.name.lower():<12}" for a in arms)
            progress.show(rec["t"], f"{states} contact={rec['contact_force']:5.1f} N")
        t_watch += scenario.period_s
        return t_watch

    async def watch() -> None:
        nonlocal t_watch
        t_watch = clock.now()
        await every(clock, record, record())  # the first record now, then every period

    watcher = asyncio.ensure_future(watch())
    try:
        results = await _supervise(arms, clock, deadline=scenario.duration_s + RUN_MARGIN_S)
    finally:
        watcher.cancel()
        await asyncio.gather(watcher, return_exceptions=True)
        for ring in rings:
            await ring.aclose()
        await cell.stop()
    progress.show(clock.now(), " ".join(f"{r.side}={r.state.name.lower()}" for r in results), final=True)
    return tuple(results)


async def _supervise(arms: Sequence[ArmDaemon], clock: SimClock, *, deadline: float) -> tuple[Result, ...]:
    """Run both daemons. Once one of them ends (its task done, or a fault), the other is asked
    for its graceful stop -- alone it would hold forever waiting for its peer, as it should
    on the real cell, where an operator takes over. Past ``deadline`` (s of run time) both are
    asked to stop."""
    import asyncio

    tasks = [asyncio.ensure_future(a.run()) for a in arms]
    def stop_all() -> None:
        for a in arms:
            a.request_stop()

    timer = asyncio.get_running_loop().call_at(clock.now() + deadline, stop_all)
    try:
        pending: set[asyncio.Future[Result]] = set(tasks)
        while pending:
            _, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_COMPLETED)
            stop_all()
    finally:
        timer.cancel()
    return tuple(t.result() for t in tasks)


def run_one(scenario: Scenario, out: Path, *, others: dict[str, dict[str, Any]] | None = None,
            plots: bool = True, devices: str = "emulated", live: view.Live | None = None) -> Outcome:
    """Run one scenario on simulated time; write telemetry, plots and summary.json to ``out``
    (and the 3D scene, :mod:`experiments.scene`; shown live on ``live``)."""
    from daemons.telemetry import TelemetryWriter
    from experiments.outcome import finish
    from experiments.planar import run_planar
    from experiments.progress import Progress
    from experiments.scene import Recorder
    from wamcell.clock import run_sim

    out.mkdir(parents=True, exist_ok=True)
    progress = Progress(scenario.name)
    tel = TelemetryWriter(out / "telemetry.mcap", keep=True)  # the summary's arrays, not a re-read
    tel.metadata("scenario", {"name": scenario.name, "law": scenario.gains.law,
                              "thesis": scenario.thesis})
    recorder = Recorder(out, tel, live=live.listener if live else None)
    try:
        if scenario.kind == "planar":
            results: tuple[Result, ...] = (run_planar(scenario, tel, progress),)
        else:
            results = run_sim(_sim_cell(scenario, tel, progress, out=out, devices=devices,
                                        observers=(recorder,)))
    finally:
        recorder.close()
        tel.close()
    data = tel.arrays()
    reason = "; ".join(f"{r.side}: {r.reason}" for r in results if not r.completed)
    return finish(scenario, out, data, completed=all(r.completed for r in results), reason=reason,
                  loops={r.side: r.loop for r in results}, others=others, plots=plots, results=results)


def parse(argv: Sequence[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="wamcell run", description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                    help="scenario names (scenarios/NAME.toml) or .toml paths; default: insertion "
                         "with variable and with constant stiffness")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--sim", action="store_true", default=True,
                      help="one process on simulated time (default)")
    mode.add_argument("--realtime", action="store_true",
                      help="emulators and both arm daemons as separate processes, in real time")
    ap.add_argument("--out", type=Path, default=Path("wamcell-out"),
                    help="output folder (default %(default)s)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--period", type=float, metavar="S",
                    help="--realtime only: control period, s (default: the scenario's, 0.002)")
    ap.add_argument("--peer-timeout", type=float, default=0.0, metavar="S",
                    help="--realtime only: the scenario's peer timeout for this run, s (default: "
                         "its own; a loaded host stalls longer than the scenarios' 20 ms)")
    ap.add_argument("--rt-priority", type=int, default=-1, metavar="N",
                    help="--realtime only: the cell and both daemons under SCHED_FIFO at priority N "
                         "(0: not; default: 10 where permitted)")
    ap.add_argument("--cpus", default="auto", metavar="PLACEMENT",
                    help="--realtime only: CPU placement, e.g. 'cell=1 left=0 right=0', 'auto' "
                         "(the default: the cell alone on the last CPU, the daemons on the others) "
                         "or 'none'")
    ap.add_argument("--ring-keys", default="", metavar="DIR",
                    help="--realtime only: the ring's credentials (wamcell-ring-keys DIR; its "
                         "ring.users must be mode 0600); default: fresh ones in the run's folder")
    ap.add_argument("--devices", choices=("emulated", "direct"), default="emulated",
                    help="--sim only: the arms' pucks on emulated CAN buses (default), or the "
                         "daemons reading the plant directly")
    ap.add_argument("--jobs", type=int, default=0, metavar="N",
                    help="--sim only: run up to N scenarios at once, each in its own process "
                         "(default: one per CPU core; the runs are the same either way)")
    ap.add_argument("-v", "--verbose", action="store_true", help="log the daemons' transitions")
    from experiments import view_options

    view_options.add_arguments(ap)
    return ap.parse_args(list(argv))


def check_out(out: Path) -> None:
    """``out`` can be created and written, before any work starts (``ConfigError`` if not)."""
    from wamcell.errors import ConfigError

    probe = out / ".wamcell-write-test"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"x" * 4096)
        probe.unlink()
    except OSError as e:
        raise ConfigError(f"--out {out}: not writable ({e.strerror or e})", key="--out", value=str(out),
                          expected="a writable folder with free space") from None


def main(argv: list[str] | None = None) -> int:
    args = parse(sys.argv[1:] if argv is None else argv)
    from experiments.outcome import conclude
    from wamcell.errors import ConfigError, WamcellError
    from wamcell.scenario import load_named

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, stream=sys.stdout,
                        format="%(levelname)s %(name)s: %(message)s")
    names = args.scenarios or list(DEFAULT_PAIR)
    try:
        scenarios = [load_named(n) for n in names]
        if args.realtime and args.view:
            raise WamcellError("--view needs --sim (the live view follows the simulation)")
        check_out(args.out)
        if args.realtime:
            from experiments.realtime import Options, ring_credentials, run_realtime

            if args.ring_keys:  # a missing or loose credentials file: one line, exit 2, no process started
                ring_credentials(args.out, args.ring_keys)

            opts = Options(period_s=args.period or 0.0, peer_timeout_s=args.peer_timeout,
                           rt_priority=args.rt_priority, cpus=args.cpus, plots=not args.no_plots,
                           ring_keys=args.ring_keys)
            return run_realtime(scenarios, args.out, opts)
        outcomes: list[Outcome] = []
        done: dict[str, dict[str, Any]] = {}
        if args.jobs < 0:
            raise ConfigError(f"--jobs {args.jobs}: expected a number of processes >= 1 (0: one "
                              "per CPU core)", key="jobs", value=args.jobs)
        jobs = args.jobs or min(len(scenarios), os.cpu_count() or 1)
        live = None
        if args.view:  # one page follows the runs one after another, in this process
            from experiments import view

            live, jobs = view.Live(args), 1
        if jobs > 1 and len(scenarios) > 1:
            outcomes = _run_parallel(scenarios, args.out, jobs, plots=not args.no_plots,
                                     devices=args.devices)
        for sc in scenarios if not outcomes else ():
            o = run_one(sc, args.out / sc.name, others=done, plots=not args.no_plots,
                        devices=args.devices, live=live)
            done[sc.name] = o.summary
            outcomes.append(o)
    except WamcellError as e:
        print(f"wamcell run: {e}", file=sys.stderr)
        return 2
    ok = conclude(outcomes, args.out, plots=not args.no_plots)
    if live is not None:
        live.finish()
    return 0 if ok else 1


#: the scenarios of a parallel run, inherited by the forked workers (see _run_parallel)
_JOBS: list[tuple[Scenario, Path, bool, str]] = []


def _job(i: int) -> tuple[Outcome | None, str]:
    """Worker: run job ``i`` of :data:`_JOBS`; (its outcome, or None and the error's text)."""
    from experiments.progress import Progress
    from wamcell.errors import WamcellError

    Progress.plain = True  # several processes share the terminal: plain lines
    sc, out, plots, devices = _JOBS[i]
    try:
        return run_one(sc, out, plots=plots, devices=devices), ""
    except WamcellError as e:  # as text: not every error pickles
        return None, str(e)


def _run_parallel(scenarios: Sequence[Scenario], out: Path, jobs: int, *, plots: bool,
                  devices: str) -> list[Outcome]:
    """Each scenario in its own forked process, ``jobs`` at a time. Each run is the same
    deterministic run as in this process (its own loop, plant and files); the comparisons
    between runs are made afterwards (``conclude`` re-checks), as for a sequential run."""
    import multiprocessing

    from wamcell.errors import ConfigError

    _JOBS[:] = [(sc, out / sc.name, plots, devices) for sc in scenarios]
    try:
        # the workers are forked once, from this thread, before the pool starts its threads
        # (a worker forked later, from a pool thread, can inherit a held lock and hang); a
        # worker may run several scenarios one after another, as a sequential run does
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            rows = pool.map(_job, range(len(scenarios)), chunksize=1)
    finally:
        _JOBS.clear()
    outcomes = []
    for sc, (outcome, error) in zip(scenarios, rows, strict=True):
        if outcome is None:
            raise ConfigError(f"{sc.name}: {error}")
        outcomes.append(outcome)
    return outcomes


if __name__ == "__main__":
    raise SystemExit(main())
