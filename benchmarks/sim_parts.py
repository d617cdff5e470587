"""Where the CPU of a ``--sim`` run goes: µs of wall time per 2 ms of simulated time, by part.

    python benchmarks/sim_parts.py [SCENARIO] [--devices emulated|direct] [--short]

Wraps the hot functions and coroutines of every part (plant, rest, truth, operator, puck and
Galil emulators, in-memory links, puck and rail drivers, estimator, law, ring, telemetry, the
daemon's own cycle) with exclusive timers: a part's figure excludes the time of timed parts it
calls, and a coroutine is timed per step (only while it runs, never while it waits). What is
left of the wall time is the asyncio loop and untimed glue. ``--short`` runs the 1 s
approach/move variant of the scenario (the determinism test's), quick to rerun; figures are
split into the start-up (homing) and the control phase (both daemons cycling).

The timers cost a few µs per call; the total is printed beside the plain wall time.

Last, a **CPU budget for real time**: in ``--realtime`` the cell (plant, truth, the puck and Galil
emulators) is one process and each arm daemon (law, cycle, drivers, estimator, ring, telemetry)
another, on the same machine. The control phase's figures, less what the timers themselves
cost (measured here: a wrapped no-op call against a plain one), give the cores each process
would need at the scenario's rate: ``cores_needed_lower_bound=`` against ``cores=``. It is a
lower bound: it leaves out the asyncio loop and glue (the wall time no part claims), the
in-memory links (socketcand/TCP and zenoh in real time, dearer), and the real-time run's own
I/O. Above the machine's cores, no scheduling of those processes can hold the rate.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import inspect
import io
import os
import sys
import tempfile
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any


class Timers:
    """Exclusive wall time per part, split by phase."""

    def __init__(self) -> None:
        self.total: dict[tuple[str, str], float] = {}
        self.calls: dict[tuple[str, str], int] = {}
        self.stack: list[list[Any]] = []  # [part, start, children]
        self.phase = "start-up"
        self.since: dict[str, float] = {}  # simulated time each phase began, s

    def enter(self, part: str) -> None:
        self.stack.append([part, time.perf_counter(), 0.0])

    def exit(self) -> None:
        part, start, children = self.stack.pop()
        dt = time.perf_counter() - start
        key = (self.phase, part)
        self.total[key] = self.total.get(key, 0.0) + dt - children
        self.calls[key] = self.calls.get(key, 0) + 1
        if self.stack:
            self.stack[-1][2] += dt


T = Timers()


class _Stepped:
    """Drive a coroutine step by step, timing each step as ``part``."""

    def __init__(self, coro: Any, part: str) -> None:
        self.coro, self.part = coro, part

    def __await__(self) -> Generator[Any, Any, Any]:
        value: Any = None
        exc: BaseException | None = None
        while True:
            T.enter(self.part)
            try:
                y = self.coro.send(value) if exc is None else self.coro.throw(exc)
            except StopIteration as e:
                T.exit()
                return e.value
            except BaseException:
                T.exit()
                raise
            T.exit()
            try:
                value, exc = (yield y), None
            except BaseException as e:  # cancellation and friends go into the coroutine
                value, exc = None, e


#: which process of a ``--realtime`` run each part runs in (the in-memory links have no
#: real-time counterpart of the same cost: socketcand/TCP and zenoh take their place).
PROCESS: dict[str, str] = {
    "plant substeps": "cell", "plant sync/ports": "cell", "truth": "cell",
    "rest (homing)": "cell", "grasp operator": "cell", "puck emulator": "cell",
    "galil emulator": "cell", "direct pucks/rail": "cell",
    "law": "daemons", "daemon cycle (rest of)": "daemons", "puck driver": "daemons",
    "rail driver": "daemons", "estimator (Kalman)": "daemons", "ring": "daemons",
    "telemetry": "daemons",
}


def budget(us_per_period: dict[str, float], calls_per_period: dict[str, float],
           overhead_us: float, period_us: float) -> dict[str, float]:
    """Cores each real-time process needs, from one phase's figures.

    ``us_per_period``: µs of wall time per control period, by part (timed); ``calls_per_period``:
    timed calls per period, by part; ``overhead_us``: what one timed call adds (µs), taken off
    each part's figure (never below 0); ``period_us``: the control period, µs. Returns
    ``cell`` and ``daemons`` (both arms) in cores, and ``total``: a lower bound, since the
    untimed loop and glue, and the transports, are not in it. Parts not in :data:`PROCESS`
    are left out.
    """
    cores = {"cell": 0.0, "daemons": 0.0}
    for part, us in us_per_period.items():
        where = PROCESS.get(part)
        if where is not None:
            cores[where] += max(us - calls_per_period.get(part, 0.0) * overhead_us, 0.0) / period_us
    cores["total"] = cores["cell"] + cores["daemons"]
    return cores


def timer_overhead_us(n: int = 200_000) -> float:
    """What wrapping adds to one call, µs: a wrapped no-op against the plain one (best of 3)."""
    class _Probe:
        def noop(self) -> None:
            return None

    plain = _Probe().noop
    saved = T.phase
    wrap(_Probe, "noop", "(timer probe)")
    timed = _Probe().noop
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            plain()
        t1 = time.perf_counter()
        for _ in range(n):
            timed()
        t2 = time.perf_counter()
        best = min(best, ((t2 - t1) - (t1 - t0)) / n * 1e6)
    for key in [k for k in T.total if k[1] == "(timer probe)"]:
        del T.total[key], T.calls[key]
    T.phase = saved
    return max(best, 0.0)


def wrap(cls: Any, name: str, part: str) -> None:
    fn = getattr(cls, name)
    if inspect.iscoroutinefunction(fn):
        @functools.wraps(fn)
        async def acall(*a: Any, **k: Any) -> Any:
            return await _Stepped(fn(*a, **k), part)
        setattr(cls, name, acall)
    else:
        @functools.wraps(fn)
        def call(*a: Any, **k: Any) -> Any:
            T.enter(part)
            try:
                return fn(*a, **k)
            finally:
                T.exit()
        setattr(cls, name, call)


def instrument() -> None:
    from daemons.arm import daemon
    from daemons.arm.adapters import DriverPucks
    from daemons.arm.control import ImpedanceLaw
    from daemons.arm.estimator import KalmanEstimator
    from daemons.arm.ring import ShmRingPort
    from daemons.puck.client import PuckClient
    from daemons.puck.driver import PuckDriver
    from daemons.rail.driver import RailDriver
    from emulators import cell
    from emulators.galil1816 import device, transport
    from emulators.plant.plant import Plant
    from emulators.wam_puck.bus import WamBusEmulator
    from shm_ring.memory import MemoryRing
    from wamcell.links import memory
    from wamcell.links.inbox import FrameInbox
    from wamcell.telemetry import TelemetryWriter

    table: list[tuple[Any, str, str]] = [
        (Plant, "_run", "plant substeps"),
        (Plant, "sync", "plant sync/ports"),
        (Plant, "set_state", "plant sync/ports"),
        (Plant, "truth", "truth"),
        (cell.SimCell, "truth_record", "truth"),
        (cell.SimCell, "_rest_until_active", "rest (homing)"),
        (cell.SimCell, "_operator", "grasp operator"),
        (cell.DirectPucks, "read_positions", "direct pucks/rail"),
        (cell.DirectPucks, "send_torques", "direct pucks/rail"),
        (cell.DirectRail, "servo", "direct pucks/rail"),
        (cell.DirectRail, "exchange", "direct pucks/rail"),
        (WamBusEmulator, "on_frame", "puck emulator"),
        (WamBusEmulator, "_sender", "puck emulator"),
        (WamBusEmulator, "_emit_due", "puck emulator"),
        (WamBusEmulator, "_receiver", "puck emulator"),
        (WamBusEmulator, "call_later", "puck emulator"),
        (device.Galil1816, "run", "galil emulator"),
        (device.Galil1816, "_sample_step", "galil emulator"),  # run's step on simulated time
        (device.Galil1816, "execute", "galil emulator"),
        (device.Galil1816, "sample", "galil emulator"),
        (memory.MemoryBus, "_deliver", "links (memory bus/stream)"),
        (memory.MemoryStream, "read", "links (memory bus/stream)"),
        (memory.MemoryStream, "write", "links (memory bus/stream)"),
        (FrameInbox, "recv", "links (memory bus/stream)"),
        (PuckDriver, "cycle", "puck driver"),
        (PuckClient, "_on_frame", "puck driver"),
        (DriverPucks, "read_positions", "puck driver"),
        (DriverPucks, "send_torques", "puck driver"),
        (RailDriver, "exchange", "rail driver"),
        (RailDriver, "start", "rail driver"),
        (KalmanEstimator, "update", "estimator (Kalman)"),
        (ImpedanceLaw, "compute", "law"),
        (ShmRingPort, "publish", "ring"),
        (ShmRingPort, "peer", "ring"),
        (MemoryRing, "publish", "ring"),
        (TelemetryWriter, "write", "telemetry"),
        (daemon.ArmDaemon, "_cycle", "daemon cycle (rest of)"),
        (daemon.ArmDaemon, "_record", "telemetry"),
    ]
    for cls, name, part in table:
        if hasattr(cls, name):
            wrap(cls, name, part)
    serve = transport.serve

    async def timed_serve(*a: Any, **k: Any) -> Any:
        return await _Stepped(serve(*a, **k), "galil emulator")
    transport.serve = timed_serve  # SimCell.start imports it when it runs  # type: ignore[assignment]

    # the phase switches when a daemon starts cycling, and again once one holds the end pose
    from wamcell.states import State

    first = daemon.ArmDaemon._cycle

    @functools.wraps(first)
    async def cycle(self: Any, tick: Any) -> Any:
        phase = "hold" if self.status.state >= State.HOLD else "control"
        if phase != T.phase and (T.phase, phase) != ("hold", "control"):
            T.phase = phase
            T.since.setdefault(phase, self.clock.now())
        return await first(self, tick)
    daemon.ArmDaemon._cycle = cycle  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="insertion")
    ap.add_argument("--devices", choices=("emulated", "direct"), default="emulated")
    ap.add_argument("--short", action="store_true", help="the 1 s variant (quick)")
    args = ap.parse_args(argv)
    from experiments.run import run_one
    from wamcell.scenario import load, load_named

    instrument()
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_named(args.scenario)
        if args.short:
            path = Path(tmp) / "short.toml"
            from experiments.variants import SHORT

            path.write_text(SHORT.format(base=sc.source))
            sc = load(path)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            out = run_one(sc, Path(tmp) / "out", plots=False, devices=args.devices)
        wall = time.perf_counter() - t0
    cycles = out.data["/left/cycle"]["t"]
    t_end = float(cycles[-1])
    t_control = T.since.get("control", float(cycles[0]))
    t_hold = T.since.get("hold", t_end)
    sim = {"start-up": t_control, "control": t_hold - t_control, "hold": t_end - t_hold}
    print(f"scenario={sc.name} devices={args.devices} sim_s={t_end:.2f} wall_s={wall:.2f}")
    print(f"simulated s per phase: start-up (rail homing and pucks waking, arms held at rest) "
          f"{sim['start-up']:.2f}, control (approach, trigger, cooperative move) {sim['control']:.2f}, "
          f"hold (end pose, stopping) {sim['hold']:.2f}")
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    parts = sorted({p for _, p in T.total}, key=lambda p: -sum(T.total.get((ph, p), 0.0) for ph in sim))
    print(f"{'part':<28}" + "".join(f"{ph + ' µs/2ms':>17}" for ph in sim) + f"{'all µs/2ms':>13}"
          f"{'calls/2ms ctl':>15}")
    tot = dict.fromkeys(sim, 0.0)
    for p in parts:
        row = []
        for ph, sim_s in sim.items():
            us = T.total.get((ph, p), 0.0) / max(sim_s, 1e-9) * 0.002 * 1e6
            tot[ph] += us
            row.append(us)
        overall = sum(T.total.get((ph, p), 0.0) for ph in sim) / t_end * 0.002 * 1e6
        calls = T.calls.get(("control", p), 0) / max(sim["control"], 1e-9) * 0.002
        print(f"{p:<28}" + "".join(f"{us:>17.1f}" for us in row) + f"{overall:>13.1f}{calls:>15.1f}")
    print(f"{'sum of parts':<28}" + "".join(f"{tot[ph]:>17.1f}" for ph in sim)
          + f"{sum(tot[ph] * sim[ph] for ph in sim) / t_end:>13.1f}")
    print(f"wall per 2 ms of sim overall: {wall / t_end * 0.002 * 1e6:.1f} µs "
          f"(the rest: asyncio loop, untimed glue, timer overhead)")
    period_us = sc.period_s * 1e6
    ctl = max(sim["control"], 1e-9)
    ctl_us = {p: T.total.get(("control", p), 0.0) / ctl * sc.period_s * 1e6 for p in parts}
    ctl_calls = {p: T.calls.get(("control", p), 0) / ctl * sc.period_s for p in parts}
    overhead = timer_overhead_us()
    need = budget(ctl_us, ctl_calls, overhead, period_us)
    print(f"CPU budget for --realtime at {1 / sc.period_s:.0f} Hz, control phase, timer cost "
          f"{overhead:.2f} µs a call taken off (lower bound: no loop, glue or transport): "
          f"cell {need['cell']:.2f} cores, both arm daemons {need['daemons']:.2f} cores")
    print(f"cores_needed_lower_bound={need['total']:.2f} cores={os.cpu_count()}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
