"""How long this machine takes a CPU away from a real-time process: the floor under issue 12.

    python benchmarks/rt_hiccups.py [--seconds 30] [--duty 0.5] [--period-ms 2]
        [--policy fifo|other] [--priority 10] [--cpus 0,1]

One probe process per CPU, pinned to it, under ``SCHED_FIFO`` at ``--priority`` (where
permitted; else it says so and runs under ``SCHED_OTHER``). Each probe works like a control
loop: per period of ``--period-ms`` it is busy for ``--duty`` of the period -- reading the
clock in a tight loop -- then sleeps to the next release point. Any gap between two clock
reads of more than 0.2 ms is time the CPU was taken from it: by the kernel (interrupts,
softirqs), by a task of higher priority, by the kernel's RT throttling (``sched_rt_runtime_us``:
a CPU whose real-time tasks ran 95 % of a second is taken from them for the rest of it), or by
the hypervisor descheduling the virtual CPU (steal, counted in ``/proc/stat``). A release point
woken more than 0.5 ms late is counted too.

Printed per CPU: gaps over 0.2 / 1 / 5 / 20 ms and the longest, late wake-ups, and the steal
time the kernel counted meanwhile (all CPUs), with the machine's load before and after. A duty
of 0.5 is under the throttling limit: gaps of tens of ms at that duty are not throttling. Run it
on a quiet machine; with ``--duty 0.97`` it shows the throttling itself (about 50 ms a second).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

GAP_S = 0.0002
LATE_S = 0.0005


def steal_ticks() -> int:
    """Steal time of all CPUs since boot, in clock ticks (``/proc/stat``, 8th field)."""
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return int(fields[8]) if len(fields) > 8 else 0


@dataclass(frozen=True)
class Settings:
    """One probe's: seconds to run, busy share of each period, period (s), policy, priority."""

    seconds: float
    duty: float
    period: float
    policy: str = "fifo"
    priority: int = 10


def probe(cpu: int, cfg: Settings, out: Any) -> None:
    """One probe pinned to ``cpu``; puts a dict of its figures on ``out`` (a queue)."""
    seconds, duty, period = cfg.seconds, cfg.duty, cfg.period
    note = ""
    os.sched_setaffinity(0, {cpu})
    if cfg.policy == "fifo":
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.priority))
        except (PermissionError, OSError) as e:
            note = f"SCHED_FIFO refused ({e}): SCHED_OTHER"
    clock = time.monotonic
    gaps: list[float] = []
    late = 0
    worst_late = 0.0
    busy = duty * period
    t_end = clock() + seconds
    release = clock()
    while True:
        now = clock()
        if now >= t_end:
            break
        lateness = now - release
        if lateness > LATE_S:
            late += 1
        worst_late = max(worst_late, lateness)
        prev = now
        stop = release + busy
        while now < stop:
            now = clock()
            if now - prev > GAP_S:
                gaps.append(now - prev)
            prev = now
        release += period
        if release < now:  # fell a whole period behind: the next release point from now
            release = now + period - (now - release) % period
        time.sleep(max(0.0, release - clock()))
    out.put({"cpu": cpu, "gaps_0.2ms": len(gaps), "gaps_1ms": sum(g > 0.001 for g in gaps),
             "gaps_5ms": sum(g > 0.005 for g in gaps), "gaps_20ms": sum(g > 0.02 for g in gaps),
             "longest_gap_ms": round(1e3 * max(gaps, default=0.0), 3),
             "late_wakeups": late, "worst_late_ms": round(1e3 * worst_late, 3), "note": note})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--duty", type=float, default=0.5, help="busy share of each period (0-1)")
    ap.add_argument("--period-ms", type=float, default=2.0)
    ap.add_argument("--policy", choices=("fifo", "other"), default="fifo")
    ap.add_argument("--priority", type=int, default=10)
    ap.add_argument("--cpus", default=None, help="comma-separated CPUs (default: all allowed)")
    args = ap.parse_args(argv)
    if not 0.0 < args.duty < 1.0:
        ap.error("--duty must be in (0, 1)")
    if args.seconds <= 0 or args.period_ms <= 0:
        ap.error("--seconds and --period-ms must be > 0")
    cpus = ([int(c) for c in args.cpus.split(",")] if args.cpus else sorted(os.sched_getaffinity(0)))
    a, b, c = os.getloadavg()
    print(f"load_before={a:.2f} {b:.2f} {c:.2f}  cpus={cpus} policy={args.policy} "
          f"priority={args.priority} duty={args.duty} period_ms={args.period_ms} seconds={args.seconds}")
    with open("/proc/sys/kernel/sched_rt_runtime_us") as f:
        runtime = f.read().strip()
    print(f"sched_rt_runtime_us={runtime} (per sched_rt_period_us; -1: no RT throttling)")
    q: mp.Queue = mp.Queue()  # type: ignore[type-arg]
    s0 = steal_ticks()
    cfg = Settings(args.seconds, args.duty, args.period_ms / 1e3, args.policy, args.priority)
    procs = [mp.Process(target=probe, args=(cpu, cfg, q)) for cpu in cpus]
    for p in procs:
        p.start()
    results = [q.get() for _ in procs]
    for p in procs:
        p.join()
    steal_s = (steal_ticks() - s0) / os.sysconf("SC_CLK_TCK")
    for r in sorted(results, key=lambda r: r["cpu"]):
        print(json.dumps(r))
    a, b, c = os.getloadavg()
    print(f"steal_s={steal_s:.2f}  (all CPUs, over {args.seconds:g} s)")
    print(f"load_after={a:.2f} {b:.2f} {c:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
