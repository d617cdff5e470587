"""Write->visible latency of the shm_ring between two processes on one host.

Definition. A writer process (``python -m shm_ring run``, node 1) publishes one record per
2 ms control cycle; the record's ``timestamp`` is the writer's ``time.monotonic()`` when
``RingNode.publish`` is called (before encoding and sending). This process (node 0) takes,
for every record, the moment it became *readable from its ring slot* — what a control cycle
polling ``ring.slot(1)`` / ``ring.require(1)`` would get: the node stamps ``received_at`` on
the receive thread right after decoding and checking the record and immediately before the
one reference assignment that makes it visible (see ``shm_ring.node``, "Threading"). The
latency is ``received_at - timestamp``: encode, the zenoh put (SHM buffer or TCP), zenoh's
delivery to its callback thread, the copy and the decode. Both sides read the same
CLOCK_MONOTONIC, so the difference is the one-way latency. The first 100 records are warm-up
and heartbeats are not counted.

Two placements, pinned with ``os.sched_setaffinity`` (ARCHITECTURE "Timing": waking a thread
on the other vCPU costs 40-50 us): both processes on one core, and on two cores. Prints one
line per placement, then the worse placement's ``median_us=`` and, last, ``p99_us=``.

The transport is the ring's default configuration (``ZenohConfig``) unless told otherwise:
``--no-shm`` plain bytes instead of SHM buffers, ``--no-lowlatency`` zenoh's ordinary (queued,
QoS) transport instead of ``lowlatency``, ``--unixsock`` a unix-socket endpoint instead of
``tcp/127.0.0.1``. ``--fifo PRIO`` runs both processes under ``SCHED_FIFO`` at ``PRIO``, as
the shipped systemd unit runs the daemon (``CPUSchedulingPolicy=fifo``); without it they are
ordinary time-shared processes competing with whatever else loads the machine (note
``uptime`` with every figure).

    PYTHONPATH=$PWD python benchmarks/ring_latency.py [--samples 2000] [--no-shm]
        [--no-lowlatency] [--unixsock] [--fifo PRIO]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from shm_ring.config import RingConfig, ZenohConfig
from shm_ring.node import RingNode
from shm_ring.record import RingRecord
from shm_ring.zenoh_backend import ZenohBackend
from wamcell.clock import RealClock

WARMUP = 100


@dataclass(frozen=True)
class Figures:
    placement: str
    cpus: tuple[int, int]
    samples: int
    median_us: float
    p99_us: float
    max_us: float

    def line(self) -> str:
        return (f"placement={self.placement} cpus=writer:{self.cpus[0]},reader:{self.cpus[1]} "
                f"samples={self.samples} median_us={self.median_us:.1f} p99_us={self.p99_us:.1f} "
                f"max_us={self.max_us:.1f}")


def _listen(a: argparse.Namespace, workdir: Path, placement: str) -> str:
    if a.unixsock:
        return f"unixsock-stream/{workdir / (placement + '.sock')}"
    return "tcp/127.0.0.1:0"


async def measure(placement: str, writer_cpu: int, reader_cpu: int, a: argparse.Namespace,
                  workdir: Path) -> Figures:
    """One run: a writer child on ``writer_cpu``, this process reading on ``reader_cpu``."""
    os.sched_setaffinity(0, {reader_cpu})
    lowlatency = not a.no_lowlatency
    cfg = RingConfig(node_id=0, nodes=(0, 1), name="bench", stale_after_s=1.0, watch_period_s=0.1,
                     heartbeat_s=0.2,
                     zenoh=ZenohConfig(listen=(_listen(a, workdir, placement),),
                                       shared_memory=not a.no_shm, lowlatency=lowlatency))
    backend = ZenohBackend(cfg.zenoh, cfg.name)
    latencies: list[float] = []

    def on_record(record: RingRecord, received_at: float) -> None:
        # received_at: when the record became readable from the slot (module doc).
        if not record.heartbeat:
            latencies.append(received_at - record.timestamp)

    async with RingNode(cfg, backend, RealClock(spin_s=0)) as node:
        node.add_listener(on_record)
        [endpoint] = backend.locators()
        flags = ["--no-shm"] * a.no_shm + ["--no-lowlatency"] * (not lowlatency)
        writer = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "shm_ring", "run", "--node", "1", "--name", "bench",
            "--connect", endpoint, "--cycles", str(a.samples + WARMUP), "--period", "0.002",
            "--stale-after", "1.0", "--cpu", str(writer_cpu), *flags,
            stdout=asyncio.subprocess.DEVNULL, env=os.environ.copy())
        try:
            await asyncio.wait_for(writer.wait(), timeout=60 + a.samples * 0.01)
        finally:
            if writer.returncode is None:
                writer.kill()
                await writer.wait()
    if writer.returncode != 0 or len(latencies) < WARMUP + 10:
        raise SystemExit(f"writer failed (status {writer.returncode}, {len(latencies)} samples)")
    us = sorted(x * 1e6 for x in latencies[WARMUP:])
    return Figures(placement, (writer_cpu, reader_cpu), len(us), statistics.median(us),
                   statistics.quantiles(us, n=100)[98], us[-1])


async def main_async(a: argparse.Namespace) -> int:
    cpus = sorted(os.sched_getaffinity(0))
    placements = [("same_core", cpus[0], cpus[0])]
    if len(cpus) > 1:
        placements.append(("cross_core", cpus[0], cpus[1]))
    else:
        print("placement=cross_core skipped: only one CPU available")
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix="ringbench") as tmp:
            for name, w, r in placements:
                fig = await measure(name, w, r, a, Path(tmp))
                print(fig.line(), flush=True)
                results.append(fig)
    finally:
        os.sched_setaffinity(0, cpus)
    transport = ("tcp" if a.no_shm else "shm") + ("" if a.no_lowlatency else "+lowlatency") \
        + ("+unixsock" if a.unixsock else "")
    sched = f"fifo:{a.fifo}" if a.fifo else "other"
    print(f"transport={transport} sched={sched} load1={os.getloadavg()[0]:.2f} summary=worse placement")
    print(f"median_us={max(f.median_us for f in results):.1f}")
    print(f"p99_us={max(f.p99_us for f in results):.1f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    p.add_argument("--samples", type=int, default=2000, help="records per placement (2 ms apart)")
    p.add_argument("--no-shm", action="store_true", help="plain TCP instead of zenoh shared memory")
    p.add_argument("--no-lowlatency", action="store_true",
                   help="zenoh's ordinary transport (tx queue, QoS) instead of lowlatency")
    p.add_argument("--unixsock", action="store_true", help="a unix-socket endpoint instead of TCP")
    p.add_argument("--fifo", type=int, default=0, metavar="PRIO",
                   help="run both processes SCHED_FIFO at this priority (needs CAP_SYS_NICE)")
    a = p.parse_args(argv)
    if a.fifo:
        # Before zenoh starts its threads: they, and the writer child, inherit the policy.
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.fifo))
    return asyncio.run(main_async(a))


if __name__ == "__main__":
    sys.exit(main())
