"""Round-trip time through the socketcand server with python-can's own client.

A server with an echo device (answers id -> id + 1) runs in a child process
(``python -m wamcell.links.socketcand_server --echo``); this process pings it with
python-can's ``socketcand`` client, one frame at a time, and prints the median and p99
round trip in µs. Run from the repository root::

    PYTHONPATH=$PWD python benchmarks/socketcand_rtt.py [--count 3000] [--runs 3]

Also measured: the same through ``open_can`` (our adapter, with its reader thread).
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import time

import can

from wamcell.links.can import open_can
from wamcell.protocols.frame import CanFrame


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def pycan_rtts(host: str, port: int, count: int) -> list[float]:
    bus = can.Bus(interface="socketcand", host=host, port=port, channel="can0", tcp_tune=True)
    try:
        out: list[float] = []
        for i in range(count + 100):  # the first 100 warm up
            msg = can.Message(arbitration_id=0x404, data=i.to_bytes(4, "big"), is_extended_id=False)
            t0 = time.perf_counter_ns()
            bus.send(msg)
            reply = bus.recv(2.0)
            t1 = time.perf_counter_ns()
            if reply is None or bytes(reply.data) != msg.data:
                raise RuntimeError(f"ping {i}: bad or no reply {reply}")
            if i >= 100:
                out.append((t1 - t0) / 1000)
        return out
    finally:
        bus.shutdown()


async def open_can_rtts(url: str, count: int) -> list[float]:
    link = await open_can(url)
    try:
        out: list[float] = []
        for i in range(count + 100):
            frame = CanFrame(0x404, i.to_bytes(4, "big"))
            t0 = time.perf_counter_ns()
            await link.send(frame)
            reply = await link.recv(timeout=2.0)
            t1 = time.perf_counter_ns()
            if reply.data != frame.data:
                raise RuntimeError(f"ping {i}: bad reply {reply}")
            if i >= 100:
                out.append((t1 - t0) / 1000)
        return out
    finally:
        await link.aclose()


def report(name: str, runs: list[list[float]]) -> None:
    medians = [statistics.median(r) for r in runs]
    p99s = [percentile(r, 0.99) for r in runs]
    print(f"{name:<34} median {statistics.median(medians):7.0f} µs   p99 {statistics.median(p99s):7.0f} µs"
          f"   (median of {len(runs)} runs x {len(runs[0])} pings)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=3000, help="pings per run")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    server = subprocess.Popen([sys.executable, "-m", "wamcell.links.socketcand_server", "--echo"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout is not None
        url = server.stdout.readline().strip()  # readiness: the server prints its URL
        if not url.startswith("socketcand://"):
            print(f"server did not start: {url!r}", file=sys.stderr)
            return 1
        hostport = url.split("//", 1)[1].split("/", 1)[0]
        host, port = hostport.rsplit(":", 1)
        report("python-can socketcand client",
               [pycan_rtts(host, int(port), args.count) for _ in range(args.runs)])
        report("open_can(socketcand://) adapter",
               [asyncio.run(open_can_rtts(url, args.count)) for _ in range(args.runs)])
    finally:
        server.terminate()
        server.wait(5)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
