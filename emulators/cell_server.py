"""``python -m emulators.cell_server --scenario insertion``: the emulated cell as a server.

Runs the plant of a scenario with its grasp operator, both WAM puck buses (socketcand on
127.0.0.1) and both Galil 1816s (TCP on 127.0.0.1), in real time, for arm daemons in other
processes. Prints one ready line (:class:`wamcell.protocols.status.CellReady`) with the URLs and
each arm's joint angles as its encoders read them (what the daemon's definePosition must be
told, 3.1.3); writes the plant's ground truth to ``--truth`` (MCAP, channel ``/cell/truth``)
every period, encoded and compressed on a writer thread (:mod:`wamcell.telemetry_thread`);
stops cleanly on SIGTERM/SIGINT.

**A duty cap, if asked** (``--duty F`` < 1; off by default): under SCHED_FIFO a process that
keeps a CPU busy for 95 % of a second is stopped by the kernel's RT throttling for the rest of
it (``sched_rt_runtime_us``: 50 ms in which no puck answers). With the cap, when the plant is
behind the pacer rests after each slice in proportion to it, so its catch-up takes at most F
of a core; the plant then falls further behind wall time (``plant_lag``) instead. Measured
once at load 36 with F = 0.75 it did not remove the 50-65 ms silences the arms' heartbeats saw,
so it stays off until measured on a quiet machine.

**The loop never blocks long** (:class:`Pacer`): the plant is advanced toward wall time by one
task in slices of at most ``--slice`` s of work between turns of the event loop, so a request
never waits behind a long catch-up; the device ports' own ``sync`` (before each read and write)
may advance it by at most ``--port-steps`` substeps, for fresh readings. The plant computes
exactly what it computes on simulated time -- the same substeps, the same per-substep rest of
an arm before its safety puck goes ACTIVE (until the plant's own time reaches the
Shift-Activate: a plant behind wall time does not let the arm go early) -- it is only *when* it
computes them that is bounded; the rails' Galil servos are sampled by the pacer on the plant's
time too (TM of plant time apart, each sample reading the sled and setting its force at one
plant instant, as on simulated time). If the host cannot keep up, plant time falls behind wall
time (``plant_lag``), never the other way. The puck emulators send each request's replies as
one burst (their wire model still runs; a loop timer cannot wait the 85 µs between replies).

Every ``--status-period`` s a status line for people and the runner's progress display
(:class:`wamcell.protocols.status.CellStatus`: time, hands closed, contact force, this process's
CPU share; the loop lag p50/p99/max since the last line: how long a callback
made ready waits for its turn, sampled every 2 ms; how far plant time is behind) -- and,
as they happen, the safety pucks' mode changes with their reasons (``cell safety left IDLE at
t=14.70s: torque 8191 > TL2 5204``). On stop, one ``STATS {json}`` line with the run's loop lag,
timer lateness and plant lag (p50/p99/max, ms), also written to ``--stats FILE``.

``--rt-priority N`` runs the process under SCHED_FIFO (needs CAP_SYS_NICE); ``--cpus 1`` (or
``0,1``) pins it to those CPUs.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from emulators.cell import SIDES, CellOptions, SimCell
from wamcell.clock import Clock, RealClock
from wamcell.errors import WamcellError
from wamcell.protocols.status import CellReady, CellStatus, encode
from wamcell.telemetry import CELL_TRUTH, TelemetryWriter
from wamcell.telemetry_thread import ThreadedWriter

#: loop-lag samples kept per window (a sample every PROBE_S: 120 s)
LAG_WINDOW = 60_000
#: how often the loop-lag probe samples, s
PROBE_S = 0.002
#: after each Shift-Activate, the safety puck's elbow speed is watched this long, s: a held
#: arm stays near rest (its approach starts at rest), a dropped or kicked one does not
ACTIVATION_WINDOW_S = 0.2


class Samples:
    """A bounded window of samples, s, with percentiles in ms."""

    def __init__(self, size: int = LAG_WINDOW) -> None:
        self._a = np.zeros(size)
        self._n = 0

    def add(self, x: float) -> None:
        self._a[self._n % self._a.size] = x
        self._n += 1

    @property
    def n(self) -> int:
        return self._n

    def summary(self) -> dict[str, float]:
        """``{"n", "p50_ms", "p99_ms", "max_ms"}`` of what is in the window."""
        a = self._a[:min(self._n, self._a.size)]
        if not a.size:
            return {"n": 0, "p50_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0}
        p50, p99 = np.percentile(a, (50, 99))
        return {"n": int(self._n), "p50_ms": float(p50) * 1e3, "p99_ms": float(p99) * 1e3,
                "max_ms": float(a.max()) * 1e3}


class Pacer:
    """Advances ``cell``'s plant toward wall time in bounded slices (module doc).

    ``slice_s``: the most work done in one turn of the event loop, s (the slice ends after the
    substep that crosses it). ``port_steps``: how many substeps a device port's ``sync`` may
    run itself (0 while an arm rests: only the pacer steps, holding it before every substep).
    """

    def __init__(self, cell: SimCell, clock: Clock, *, slice_s: float = 0.0004,
                 port_steps: int = 2, duty: float = 1.0) -> None:
        self.cell, self.clock = cell, clock
        self.plant = cell.plant
        #: the rails' Galils, sampled here on plant time when the cell runs no servo tasks
        #: (``CellOptions.galil_task`` False: :meth:`sample_rails`)
        self.galils = [] if cell.options.galil_task else list(cell.galils.values())
        self.h = self.plant.substep
        self.slice_s = slice_s
        self.port_steps = port_steps
        #: the most of a core the pacer's catch-up may take (``duty`` module doc)
        self.duty = duty
        self.rests = 0            #: pauses the duty cap made while the plant was behind
        self.resting = True
        self.steps = 0            #: substeps run by the pacer
        self.slices = 0
        self.lag = Samples()      #: plant time behind wall time at each slice's start, s
        self.base = 0.0

    def attach(self) -> None:
        """From now on the plant follows :meth:`now`, offset so that its time goes on, and the
        Galils' samples are taken on its time from here."""
        self.base = self.clock.now() - self.plant.time
        for g in self.galils:  # before the plant reads now(), which they bound
            g.follow(self.base + self.plant.time)
        self.plant.attach_clock(self.now)

    def now(self) -> float:
        """What the plant's ``sync`` sees as now: wall time, but at most ``port_steps``
        substeps (plus half a substep, against rounding) past the plant's own time, and never
        past a Galil sample not yet taken (:meth:`sample_rails` takes it before the plant goes
        on: a port's sync does not step the rail servo's plant between its samples)."""
        cap = (0 if self.resting else self.port_steps) + 0.5
        limit = self.base + self.plant.time + cap * self.h
        for g in self.galils:
            limit = min(limit, g.next_sample_at + 0.5 * self.h)
        return min(self.clock.now(), limit)

    def sample_rails(self) -> None:
        """The Galil samples due at the plant's time (on the clock), before it steps on."""
        t = self.base + self.plant.time
        for g in self.galils:
            g.sample_until(t)

    def behind(self) -> float:
        """Plant time behind wall time, s."""
        return self.clock.now() - (self.base + self.plant.time)

    def due(self) -> bool:
        """Whether a substep boundary has passed (as the plant's ``sync`` rounds it)."""
        return self.behind() >= self.h * (1 - 1e-9)

    def run_slice(self) -> int:
        """Substeps toward now, at most ~``slice_s`` of work; how many were run."""
        p, h, cell = self.plant, self.h, self.cell
        stop = time.perf_counter() + self.slice_s
        n = 0
        while self.due():
            if self.resting:  # the plant's time on the clock: a later Shift-Activate is not yet
                self.resting = cell.hold_resting(self.base + p.time)
            self.sample_rails()
            p.step(h)
            n += 1
            if time.perf_counter() >= stop:
                break
        self.steps += n
        return n

    async def run(self) -> None:
        while True:
            if not self.due():  # to the next substep boundary (a timerfd: no ms rounding)
                await self.clock.sleep_until(self.base + self.plant.time + self.h)
                continue
            self.lag.add(self.behind())
            self.slices += 1
            t0 = time.perf_counter()
            self.run_slice()
            if self.duty < 1.0 and self.due():  # behind: rest in proportion, never run flat out
                self.rests += 1
                await self.clock.sleep_until(self.clock.now() + (time.perf_counter() - t0)
                                             * (1.0 - self.duty) / self.duty)
            await asyncio.sleep(0)  # the I/O that became ready meanwhile goes first


class GcCount:
    """Garbage collections of this process by generation, with the longest pause (s)."""

    def __init__(self) -> None:
        self.collections = [0, 0, 0]
        self.pause_max_s = 0.0
        self._t = 0.0

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t = time.perf_counter()
            return
        self.collections[info.get("generation", 0)] += 1
        self.pause_max_s = max(self.pause_max_s, time.perf_counter() - self._t)

    def as_dict(self) -> dict[str, object]:
        return {"collections": list(self.collections), "pause_max_ms": self.pause_max_s * 1e3}


def freeze_heap() -> GcCount:
    """Collect, then ``gc.freeze()`` what start-up built (the plant, pinocchio's model, the
    emulators): a later collection walks only what the run allocates -- a full collection
    of the unfrozen heap is a pause of several ms in the middle of the arms' cycles. Counts
    the collections from here."""
    gc.collect()
    gc.freeze()
    count = GcCount()
    gc.callbacks.append(count)
    return count


@dataclass
class Activation:
    """One Shift-Activate of an arm: when (s from the cell's start), the safety puck's peak
    elbow speed in the first ``ACTIVATION_WINDOW_S`` (m/s), how and when the ACTIVE ended."""

    t: float
    peak_m_s: float = 0.0
    ended: str | None = None
    lasted_s: float | None = None

    def as_dict(self) -> dict[str, object]:
        return {"t": round(self.t, 4), "peak_m_s": round(self.peak_m_s, 4), "ended": self.ended,
                "lasted_s": None if self.lasted_s is None else round(self.lasted_s, 4)}


class Status:
    """The status and safety lines of the module doc, and the loop-lag probe."""

    def __init__(self, cell: SimCell, t0: float, pacer: Pacer | None = None) -> None:
        self.cell, self.t0, self.pacer = cell, t0, pacer
        self._cpu = (time.monotonic(), time.process_time())
        self._said = dict.fromkeys(SIDES, 0)
        self.lag = Samples()       #: ready-to-run wait of a callback, s (the whole run)
        self.timer = Samples()     #: lateness of a 1 ms loop timer, s
        self._window = Samples()   #: lag since the last status line
        self.gc: GcCount | None = None
        #: per side, each Shift-Activate (:class:`Activation`)
        self.activations: dict[str, list[Activation]] = {s: [] for s in SIDES}
        self._seen = dict.fromkeys(SIDES, 0)

    def watch_activation(self) -> None:
        """Each probe: the safety pucks' elbow speed in the window after a Shift-Activate, and
        how each ACTIVE ended (issue 17's "held at activation", seen by the cell)."""
        now = self.cell.clock.now() - self.t0
        for side, bus in self.cell.buses.items():
            runs, safety = self.activations[side], bus.safety
            for t, mode, why in safety.transitions[self._seen[side]:]:
                if mode == "ACTIVE":
                    runs.append(Activation(t - self.t0))
                elif runs and runs[-1].ended is None:
                    runs[-1].ended, runs[-1].lasted_s = why, t - self.t0 - runs[-1].t
            self._seen[side] = len(safety.transitions)
            if runs and runs[-1].ended is None and now - runs[-1].t <= ACTIVATION_WINDOW_S:
                runs[-1].peak_m_s = max(runs[-1].peak_m_s, safety.speed)

    def safety_lines(self) -> list[str]:
        out = []
        for side, bus in self.cell.buses.items():
            moves = bus.safety.transitions
            out += [f"cell safety {side} {mode} at t={t - self.t0:.3f}s: {why}"
                    for t, mode, why in moves[self._said[side]:]]
            self._said[side] = len(moves)
        return out

    def line(self) -> CellStatus:
        rec = self.cell.truth_record()
        grasped = [s for s in SIDES if s in self.cell.grasped_at]
        wall, cpu = time.monotonic(), time.process_time()
        share = (cpu - self._cpu[1]) / max(wall - self._cpu[0], 1e-9)
        self._cpu = (wall, cpu)
        w, self._window = self._window.summary(), Samples()
        behind = round(self.pacer.behind() * 1e3, 2) if self.pacer is not None else None
        return CellStatus(t=round(rec["t"] - self.t0, 3), grasped=grasped,
                          contact_N=round(float(rec["contact_force"]), 2), cpu=round(share, 3),
                          lag_ms=[round(w[k], 3) for k in ("p50_ms", "p99_ms", "max_ms")],
                          plant_lag_ms=behind)

    def stats(self) -> dict[str, object]:
        """The run's figures for the ``STATS`` line (module doc)."""
        out: dict[str, object] = {"loop_lag": self.lag.summary(), "timer_late": self.timer.summary()}
        if self.pacer is not None:
            out["plant_lag"] = self.pacer.lag.summary()
            out["pacer"] = {"steps": self.pacer.steps, "slices": self.pacer.slices,
                            "slice_ms": self.pacer.slice_s * 1e3, "port_steps": self.pacer.port_steps,
                            "duty": self.pacer.duty, "rests": self.pacer.rests}
        if self.gc is not None:
            out["gc"] = self.gc.as_dict()
        out["activations"] = {side: [a.as_dict() for a in runs] for side, runs in self.activations.items()}
        return out

    async def run(self, every: float) -> None:
        loop = asyncio.get_running_loop()
        next_line = loop.time() + every
        due = loop.time()
        while True:
            due += PROBE_S
            await asyncio.sleep(max(0.0, due - loop.time()))
            t = loop.time()
            self.timer.add(t - due)
            due = max(due, t - PROBE_S)  # after a stall the probe goes on from now
            await asyncio.sleep(0)  # how long a ready callback waits for its turn
            lag = loop.time() - t
            self.lag.add(lag)
            self._window.add(lag)
            self.watch_activation()
            for text in self.safety_lines():
                _say(text)
            if loop.time() >= next_line:
                next_line += every
                _say(encode(self.line()))


def _say(line: str) -> None:
    """A line to stdout; a reader that went away does not stop the cell."""
    with contextlib.suppress(BrokenPipeError, ValueError):
        print(line, flush=True)


@dataclass(frozen=True)
class ServeOptions:
    period_s: float = 0.002        #: truth sample period, s
    status_s: float = 1.0          #: s between status lines
    slice_s: float = 0.0004        #: the pacer's most work per turn of the loop, s
    port_steps: int = 2            #: substeps a device port's sync may run itself
    #: the most of a core the pacer's catch-up takes (module doc: RT throttling)
    duty: float = 1.0
    stats: Path | None = None      #: the STATS json also here


async def serve(scenario: Path, truth: Path | None, period_s: float = 0.002, log_dir: Path | None = None,
                status_s: float = 1.0, *, opts: ServeOptions | None = None) -> None:
    o = opts or ServeOptions(period_s=period_s, status_s=status_s)
    clock = RealClock(spin_s=0.0, precise=True)
    cell = SimCell(scenario, clock, CellOptions(rest_task=False, galil_task=False, pace_replies=False),
                   devices="emulated", log_dir=log_dir)
    home = {s: [round(float(x), 9) for x in cell.plant.joint_positions(i)] for i, s in enumerate(SIDES)}
    await cell.start()
    pacer = Pacer(cell, clock, slice_s=o.slice_s, port_steps=o.port_steps, duty=o.duty)
    pacer.attach()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    tel = None
    if truth is not None:
        tel = ThreadedWriter(TelemetryWriter(truth, epoch_ns=time.time_ns() - round(clock.now() * 1e9)))
        tel.channel("/cell/truth", CELL_TRUTH)
    tasks: list[asyncio.Future[None]] = []
    status = Status(cell, clock.now(), pacer)
    def pacer_ended(task: asyncio.Future[None]) -> None:  # the plant stops with it: say why, stop
        if not task.cancelled():
            _say(f"cell ERROR: the pacer ended: {task.exception()!r}")
            stop.set()

    try:
        tasks.append(asyncio.ensure_future(pacer.run()))
        tasks[-1].add_done_callback(pacer_ended)
        urls = await cell.serve()
        status.gc = freeze_heap()
        tasks.append(asyncio.ensure_future(status.run(o.status_s)))
        print(encode(CellReady(can=urls["can"], galil=urls["galil"], home=home)), flush=True)
        t = clock.now()
        while not stop.is_set():
            if tel is not None:
                rec = cell.truth_record()
                tel.write("/cell/truth", rec["t"], rec)
            t += o.period_s
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), max(0.0, t - clock.now()))
    finally:
        for task in tasks:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await cell.stop()
        if tel is not None:
            tel.close()
        figures = json.dumps(status.stats())
        _say("STATS " + figures)
        if o.stats is not None:
            o.stats.write_text(figures + "\n")


def pin_cpus(spec: str) -> set[int]:
    """``"1"`` or ``"0,1"`` -> that CPU set for this process (threads started later inherit it);
    ValueError for a malformed list, OSError if the kernel refuses it."""
    cpus = {int(c) for c in spec.split(",") if c.strip()}
    if not cpus:
        raise ValueError(f"no CPUs in {spec!r}")
    os.sched_setaffinity(0, cpus)
    return cpus


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m emulators.cell_server", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, required=True, help="scenario .toml file")
    ap.add_argument("--truth", type=Path, help="write the ground truth here (MCAP)")
    ap.add_argument("--period", type=float, default=0.002, help="truth sample period, s")
    ap.add_argument("--log-dir", type=Path, help="candump logs of both buses here")
    ap.add_argument("--status-period", type=float, default=1.0, help="s between status lines")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="run under SCHED_FIFO at priority N (needs CAP_SYS_NICE)")
    ap.add_argument("--cpus", default="", metavar="LIST", help="pin to these CPUs, e.g. 1 or 0,1")
    ap.add_argument("--slice", type=float, default=0.0004, metavar="S",
                    help="the pacer's most physics work per turn of the event loop, s")
    ap.add_argument("--port-steps", type=int, default=2, metavar="N",
                    help="substeps a device port's read or write may run itself")
    ap.add_argument("--duty", type=float, default=1.0, metavar="F",
                    help="the most of a core the plant's catch-up may take (0 < F <= 1; default 1: no cap)")
    ap.add_argument("--stats", type=Path, help="write the run's loop-lag figures here (JSON)")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if not (0 < args.slice <= 0.01 and 0 <= args.port_steps <= 20 and 0 < args.duty <= 1):
        print(f"cell_server: --slice {args.slice} (0 < s <= 0.01) / --port-steps {args.port_steps} "
              f"(0..20) / --duty {args.duty} (0 < F <= 1) out of range", file=sys.stderr)
        return 2
    if args.cpus:
        try:
            pin_cpus(args.cpus)
        except (OSError, ValueError) as e:
            print(f"cell_server: --cpus {args.cpus}: {e}", file=sys.stderr)
            return 2
    if args.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except (OSError, ValueError) as e:
            print(f"cell_server: --rt-priority {args.rt_priority}: {e}", file=sys.stderr)
            return 2
    try:
        asyncio.run(serve(args.scenario, args.truth, log_dir=args.log_dir, opts=ServeOptions(
            period_s=args.period, status_s=args.status_period, slice_s=args.slice,
            port_steps=args.port_steps, duty=args.duty, stats=args.stats)))
    except WamcellError as e:
        print(f"cell_server: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
