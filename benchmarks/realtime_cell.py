"""The insertion in real time, measured: the emulated cell and both arm daemons as processes.

    python benchmarks/realtime_cell.py [--period S] [--rt-priority N] [--cpus PLACEMENT]
                                       [--no-sim] [--out DIR]
    python benchmarks/realtime_cell.py --one-arm 60 [--period 0.001]

Default mode: runs ``wamcell run insertion --sim`` (the reference outcome; niced), then the
same scenario with ``--realtime`` (:class:`experiments.realtime.RealtimeRun`: SCHED_FIFO where
permitted, the daemons one priority above the cell), and meanwhile a **bare zenoh** pair -- two
processes placed like the daemons, one putting its ``time.monotonic()`` at the control rate,
the other timing each sample's arrival -- so ``ring/bare_zenoh`` compares the ring's
write→visible p99 with zenoh's own in the same run. Prints per arm: completed, missed release
points (and as a share of the release points), period and lateness p99, puck reply p50/p99,
TPX;PA round trip p99, the peer record's age at use p99 (in periods), the garbage collections
while cycling; the cell's loop lag p50/p99/max and how far its plant lagged; the ground truth
(peak contact force, ...) beside the ``--sim`` run's; the targets of issue 12 with pass/miss.

``--one-arm SECONDS``: one arm daemon against the cell (no peer) at ``--period`` (default
1 kHz) for that long after its first cycle; prints its missed release points.

Always prints ``uptime`` first: figures from a loaded machine are the machine's, not the code's.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SIDES = ("left", "right")


def uptime() -> str:
    try:
        return str(subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout).strip()
    except OSError:
        return "uptime: n/a"


# --------------------------------------------------------------------------- bare zenoh


def _zenoh_session(listen: list[str], connect: list[str]) -> Any:
    import zenoh

    from shm_ring.config import ZenohConfig
    from shm_ring.zenoh_backend import zenoh_config

    return zenoh.open(zenoh_config(ZenohConfig(listen=tuple(listen), connect=tuple(connect),
                                               shared_memory=False)))


def _place(cpus: str, prio: int) -> None:
    if cpus:
        os.sched_setaffinity(0, {int(c) for c in cpus.split(",")})
    if prio > 0:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))


def zenoh_sub(port: int, out: Path, cpus: str, prio: int) -> int:
    """Child: listen, time every sample's arrival (``now - its stamp``) until SIGTERM."""
    _place(cpus, prio)
    session = _zenoh_session([f"tcp/127.0.0.1:{port}"], [])
    lat: list[float] = []

    def on(sample: Any) -> None:
        lat.append(time.monotonic() - float(bytes(sample.payload.to_bytes())[:24].decode()))

    sub = session.declare_subscriber("wamcell/bench/bare", on)
    print("LISTENING", flush=True)
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    while not stop[0]:
        time.sleep(0.05)
    sub.undeclare()
    session.close()
    out.write_text(json.dumps(lat[50:]))  # the first samples include the connection's set-up
    return 0


def zenoh_pub(port: int, period: float, cpus: str, prio: int) -> int:
    """Child: put ``time.monotonic()`` (padded to a ring record's size) every ``period``."""
    _place(cpus, prio)
    session = _zenoh_session([], [f"tcp/127.0.0.1:{port}"])
    pub = session.declare_publisher("wamcell/bench/bare")
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    t = time.monotonic()
    while not stop[0]:
        t += period
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            t = time.monotonic()
        pub.put(f"{time.monotonic():<24.9f}".encode() + bytes(176))
    pub.undeclare()
    session.close()
    return 0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class BareZenoh:
    """The pair of :func:`zenoh_sub` / :func:`zenoh_pub` processes, for the run's duration."""

    def __init__(self, out: Path, period: float, cpus: str, prio: int) -> None:
        self.out, self.period, self.cpus, self.prio = out / "bare_zenoh.json", period, cpus, prio
        self.procs: list[subprocess.Popen[str]] = []

    def start(self) -> None:
        port = _free_port()
        me = [sys.executable, str(Path(__file__).resolve())]
        common = ["--cpus-child", self.cpus, "--prio-child", str(self.prio)]
        sub = subprocess.Popen([*me, "--zenoh-sub", str(port), "--zenoh-out", str(self.out), *common],
                               stdout=subprocess.PIPE, text=True)
        self.procs.append(sub)
        assert sub.stdout is not None
        sub.stdout.readline()  # LISTENING
        self.procs.append(subprocess.Popen([*me, "--zenoh-pub", str(port), "--zenoh-period",
                                            str(self.period), *common], text=True))

    def stop(self) -> np.ndarray:
        for p in reversed(self.procs):
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        try:
            return np.array(json.loads(self.out.read_text()))
        except (OSError, ValueError):
            return np.zeros(0)


# --------------------------------------------------------------------------- the runs


def sim_reference(out: Path) -> dict[str, Any]:
    """``wamcell run insertion --sim`` (niced); its summary."""
    where = out / "sim"
    cmd = ["nice", "-n", "10", sys.executable, "-m", "experiments", "run", "insertion", "--sim",
           "--no-plots", "--out", str(where)]
    subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    path = where / "insertion" / "summary.json"
    return dict(json.loads(path.read_text())) if path.exists() else {}


def _ms(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x / 1e3:.2f}"


async def realtime(out: Path, args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any], np.ndarray]:
    from experiments.realtime import Options, RealtimeRun, finish, placement, rt_priority
    from wamcell.scenario import load_named

    opts = Options(period_s=args.period, rt_priority=args.rt_priority, cpus=args.cpus, plots=False,
                   peer_timeout_s=args.peer_timeout)
    where = out / "realtime"
    where.mkdir(parents=True, exist_ok=True)
    run = RealtimeRun(load_named("insertion"), where, opts)
    period = args.period or run.scenario.period_s
    bare = BareZenoh(where, period, placement(args.cpus).get("left", ""), rt_priority(opts))
    bare.start()
    try:
        results = await run.run()
    finally:
        lat = bare.stop()
    outcome = finish(run.scenario, where, results, others={}, plots=False)
    return results, outcome.summary, lat


def targets(rows: dict[str, Any]) -> list[tuple[str, bool]]:
    return [
        ("both arms complete", rows["completed"]),
        ("missed release points <= 1 %", rows["missed_share"] <= 0.01),
        ("puck reply p99 <= 1.5 ms", rows["puck_p99_us"] <= 1500),
        ("cell loop-lag p99 <= 1 ms", rows["lag_p99_ms"] <= 1.0),
        ("peer age at use p99 <= 2 periods", rows["peer_age_periods"] <= 2.0),
        ("peak contact within 15 % of --sim", rows["contact_ratio_ok"]),
        ("ring/bare_zenoh <= 1.2", rows["ring_over_bare"] <= 1.2),
    ]


def report(results: dict[str, Any], summary: dict[str, Any], sim: dict[str, Any], bare: np.ndarray,
           out: Path) -> dict[str, Any]:
    cell_path = out / "realtime" / "cell-stats.json"
    cell = json.loads(cell_path.read_text()) if cell_path.exists() else {}
    rows: list[tuple[str, ...]] = [("", *SIDES)]

    def get(side: str, *path: str) -> Any:
        v: Any = results[side]
        for p in path:
            v = v.get(p) if isinstance(v, dict) else None
        return v

    def share(side: str) -> float:
        loop = get(side, "loop") or {}
        cycles, missed = loop.get("cycles", 0), loop.get("missed", 0)
        return float(missed) / max(cycles + missed, 1)

    period_us = 1e6 / (get("left", "loop", "rate_hz") or 500.0)
    table: tuple[tuple[str, Callable[[str], str]], ...] = (
        ("exit / completed", lambda s: f"{get(s, 'exit')} / {get(s, 'completed')}"),
        ("reason", lambda s: str(get(s, "reason"))[:60]),
        ("cycles", lambda s: str(get(s, "loop", "cycles"))),
        ("missed release points", lambda s: f"{get(s, 'loop', 'missed')} ({share(s):.2%})"),
        ("period p99 (ms)", lambda s: _ms(get(s, "loop", "period_p99_us"))),
        ("lateness p99 (ms)", lambda s: _ms(get(s, "loop", "lateness_p99_us"))),
        ("puck reply p50 (ms)", lambda s: _ms(get(s, "pucks", "latency_p50_us"))),
        ("puck reply p99 (ms)", lambda s: _ms(get(s, "pucks", "latency_p99_us"))),
        ("TPX;PA round trip p99 (ms)", lambda s: _ms(get(s, "loop", "rail_rtt_p99_us"))),
        ("peer age at use p99 (ms)", lambda s: _ms(get(s, "loop", "peer_age_p99_us"))),
        ("ring write->visible p99 (ms)", lambda s: _ms(get(s, "ring", "latency_us", "p99"))),
        ("gc collections gen0/1/2", lambda s: f"{get(s, 'loop', 'gc_gen0')}/{get(s, 'loop', 'gc_gen1')}/"
                                              f"{get(s, 'loop', 'gc_gen2')}"),
        ("gc pause max (ms)", lambda s: _ms(get(s, "loop", "gc_pause_max_us"))),
        ("process CPU (share of a core)", lambda s: f"{get(s, 'cpu') or 0:.2f}"),
    )
    for label, fn in table:
        rows.append((label, *(fn(s) for s in SIDES)))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    print("\nper arm:")
    print("\n".join("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows))

    lag, plant = cell.get("loop_lag", {}), cell.get("plant_lag", {})
    print(f"\ncell: loop lag p50/p99/max {lag.get('p50_ms', math.nan):.2f}/{lag.get('p99_ms', math.nan):.2f}/"
          f"{lag.get('max_ms', math.nan):.2f} ms; plant behind wall time p50/p99/max "
          f"{plant.get('p50_ms', math.nan):.2f}/{plant.get('p99_ms', math.nan):.2f}/"
          f"{plant.get('max_ms', math.nan):.2f} ms")
    for side, runs in (cell.get("activations") or {}).items():
        for a in runs:  # issue 17, held at activation: a held arm stays near rest after it
            end = ("still ACTIVE" if a["ended"] is None
                   else f"ACTIVE ended after {a['lasted_s']:.3f} s: {a['ended']}")
            print(f"activation {side} at t={a['t']:.2f} s: peak elbow speed {a['peak_m_s']:.3f} m/s "
                  f"in the first 0.2 s; {end}")
    def phases(s: str) -> str:
        return " ".join(f"{ph} {_ms(get(s, 'loop', f'phase_{ph}_p50_us'))}/"
                        f"{_ms(get(s, 'loop', f'phase_{ph}_p99_us'))}"
                        for ph in ("pucks", "law", "torques", "rail", "ring", "telemetry"))
    print("cycle phases p50/p99 (ms): " + "; ".join(f"{s} {phases(s)}" for s in SIDES))
    print("stale position cycles / rail replies still out: " + "; ".join(
        f"{s} {get(s, 'loop', 'stale_positions')}/{get(s, 'loop', 'rail_pending')}" for s in SIDES)
        + f"; cell gc {cell.get('gc')}")
    ring_p99 = max((get(s, "ring", "latency_us", "p99") or math.inf) for s in SIDES) / 1e6
    bare_p99 = float(np.percentile(bare, 99)) if bare.size else math.nan
    ratio = ring_p99 / bare_p99 if bare.size else math.inf
    bare_p50 = float(np.median(bare)) * 1e3 if bare.size else math.nan
    print(f"ring: write->visible p99 {ring_p99 * 1e3:.2f} ms (worse arm); bare zenoh p99 "
          f"{bare_p99 * 1e3:.2f} ms (p50 {bare_p50:.2f} ms, n={bare.size}); "
          f"ring/bare_zenoh = {ratio:.2f}")

    keys = ("completed", "peak_contact_force_N", "max_internal_force_N", "duration_s")
    print("\nground truth       realtime      sim")
    for k in keys:
        print(f"  {k:<22} {summary.get(k)!s:<13} {sim.get(k)!s}")
    rt_peak, sim_peak = summary.get("peak_contact_force_N"), sim.get("peak_contact_force_N")
    ok_contact = bool(rt_peak is not None and sim_peak and abs(rt_peak - sim_peak) <= 0.15 * sim_peak)
    peer_age = max((get(s, "loop", "peer_age_p99_us") or math.inf) for s in SIDES)
    figures = {
        "completed": all(bool(get(s, "completed")) for s in SIDES),
        "missed_share": max(share(s) for s in SIDES),
        "puck_p99_us": max((get(s, "pucks", "latency_p99_us") or math.inf) for s in SIDES),
        "lag_p99_ms": lag.get("p99_ms", math.inf),
        "peer_age_periods": peer_age / period_us,
        "contact_ratio_ok": ok_contact,
        "ring_over_bare": ratio,
    }
    print("\ntargets (issue 12):")
    for text, ok in targets(figures):
        print(f"  [{'met' if ok else 'MISSED'}] {text}")
    return figures


async def one_arm(out: Path, args: argparse.Namespace) -> None:
    """One arm daemon against the cell, no peer, ``args.period`` for ``args.one_arm`` s."""
    from experiments.realtime import (
        Options,
        arm_config,
        cell_priority,
        dump_toml,
        placement,
        ready_of,
        rt_priority,
    )
    from wamcell.procs import Proc, python_module
    from wamcell.scenario import load_named

    opts = Options(period_s=args.period or 0.001, rt_priority=args.rt_priority, cpus=args.cpus)
    prio, cpus = rt_priority(opts), placement(args.cpus)
    sc = load_named("insertion")
    source = str(Path(sc.source).resolve())  # noqa: ASYNC240 -- once, before anything runs
    where = out / "one_arm"
    where.mkdir(parents=True, exist_ok=True)
    cell = Proc("cell", python_module("emulators.cell_server", "--scenario", source,
                                      "--rt-priority", str(cell_priority(prio)),
                                      "--stats", str(where / "cell-stats.json"),
                                      *(["--cpus", cpus["cell"]] if "cell" in cpus else [])),
                log=where / "cell.log")
    await cell.start()
    try:
        ready = await cell.wait_for(ready_of, 120.0, what="ready line")
        cfg = arm_config("left", sc, ready, where, ring={"zenoh": {"listen": ["tcp/127.0.0.1:0"]}},
                         period_s=opts.period_s, rt_priority=prio, cpus=cpus.get("left", ""))
        cfg["loop"]["peer_wait_s"] = 0.0
        (where / "left.toml").write_text(dump_toml(cfg))
        arm = Proc("left", python_module("daemons.arm", "--config", str(where / "left.toml")),
                   log=where / "left.log")
        await arm.start()
        try:
            await arm.wait_line(r"start-up done", 120.0)
            await asyncio.sleep(args.one_arm)
        finally:
            await arm.stop(20.0)
    finally:
        await cell.stop(10.0)
    res = json.loads((where / "left.json").read_text())
    loop = res.get("loop", {})
    cycles, missed = loop.get("cycles", 0), loop.get("missed", 0)
    pucks = res.get("pucks", {})
    print(f"\none arm at {1 / opts.period_s:.0f} Hz for {args.one_arm:.0f} s: cycles {cycles}, missed "
          f"release points {missed} ({missed / max(cycles + missed, 1):.2%}); period p99 "
          f"{_ms(loop.get('period_p99_us'))} ms, lateness p99 {_ms(loop.get('lateness_p99_us'))} ms, "
          f"puck reply p50/p99 {_ms(pucks.get('latency_p50_us'))}/{_ms(pucks.get('latency_p99_us'))} ms; "
          f"ended: {res.get('state')} ({res.get('reason')})")
    print(f"  [{'met' if missed <= 0.01 * (cycles + missed) and cycles else 'MISSED'}] "
          "one arm at 1 kHz: missed release points <= 1 %")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--period", type=float, default=0.0, help="control period, s (default: the scenario's)")
    ap.add_argument("--rt-priority", type=int, default=-1,
                    help="SCHED_FIFO priority (-1: 10 where permitted)")
    ap.add_argument("--cpus", default="auto",
                    help="placement, e.g. 'cell=1 left=0 right=0', 'auto' (the default, as "
                         "wamcell run --realtime) or 'none'")
    ap.add_argument("--peer-timeout", type=float, default=0.0, metavar="S",
                    help="the scenario's peer timeout for this run, s (default: its own)")
    ap.add_argument("--no-sim", action="store_true", help="skip the --sim reference run")
    ap.add_argument("--out", type=Path, help="keep the outputs here (default: a temporary folder)")
    ap.add_argument("--one-arm", type=float, default=0.0, metavar="S", help="one arm, no peer, for S s")
    # the bare zenoh children
    ap.add_argument("--zenoh-sub", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--zenoh-pub", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--zenoh-out", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--zenoh-period", type=float, default=0.002, help=argparse.SUPPRESS)
    ap.add_argument("--cpus-child", default="", help=argparse.SUPPRESS)
    ap.add_argument("--prio-child", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    # the bare-zenoh children import shm_ring too: the tree first, whatever PYTHONPATH says
    sys.path.insert(0, str(ROOT))
    if args.zenoh_sub:
        return zenoh_sub(args.zenoh_sub, args.zenoh_out, args.cpus_child, args.prio_child)
    if args.zenoh_pub:
        return zenoh_pub(args.zenoh_pub, args.zenoh_period, args.cpus_child, args.prio_child)
    print(uptime())
    print(f"{os.cpu_count()} CPUs; python {sys.version.split()[0]}")
    with tempfile.TemporaryDirectory(prefix="wamcell-rt-") as tmp:
        out = args.out or Path(tmp)
        if args.one_arm:
            asyncio.run(one_arm(out, args))
            print(uptime())
            return 0
        t0 = time.monotonic()
        sim = {} if args.no_sim else sim_reference(out)
        if not args.no_sim:
            print(f"--sim reference: {time.monotonic() - t0:.0f} s")
        results, summary, bare = asyncio.run(realtime(out, args))
        report(results, summary, sim, bare, out)
        print(uptime())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
