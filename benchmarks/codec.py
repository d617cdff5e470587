"""Puck codec throughput: packed positions and torques, both directions (frames per second).

Each figure is the median of 5 runs of N frames on one core (time.perf_counter). A two-arm
cell at 500 Hz needs 10,000 frames/s; the goal is >= 200,000 frames/s per operation.

    python benchmarks/codec.py [N]
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable

from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame

RUNS = 5


def _rate(fn: Callable[[int], None], n: int) -> float:
    rates = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        fn(n)
        rates.append(n / (time.perf_counter() - t0))
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    n = int(args[0]) if args else 100_000
    counts = [(i * 7919) % 4_000_000 - 2_000_000 for i in range(1024)]
    torques = [[(i % 16000) - 8000.5, 12.25, -3.75, float(i % 7)] for i in range(1024)]
    pos_frames = [puck.make_position_reply(1 + i % 7, c) for i, c in enumerate(counts)]
    tq_frames = [puck.make_torques(1, t) for t in torques]
    make_pos, parse_pos = puck.make_position_reply, puck.parse_position
    make_tq, parse_tq = puck.make_torques, puck.parse_torques

    def pack_positions(k: int) -> None:
        for i in range(k):
            make_pos(1 + (i & 3), counts[i & 1023])

    def unpack_positions(k: int) -> None:
        for i in range(k):
            parse_pos(pos_frames[i & 1023])

    def pack_torques(k: int) -> None:
        for i in range(k):
            make_tq(1, torques[i & 1023])

    def unpack_torques(k: int) -> None:
        for i in range(k):
            parse_tq(tq_frames[i & 1023])

    def frame_only(k: int) -> None:  # the CanFrame value alone, for scale
        for _ in range(k):
            CanFrame(0x423, b"\x80\x00\x00")

    print(f"puck codec throughput, frames/s, median of {RUNS} runs x {n} frames, one core")
    for name, fn in (
        ("pack positions   (device: make_position_reply)", pack_positions),
        ("unpack positions (host: parse_position)", unpack_positions),
        ("pack torques     (host: make_torques, 4 slots)", pack_torques),
        ("unpack torques   (device: parse_torques)", unpack_torques),
        ("CanFrame construction alone", frame_only),
    ):
        print(f"  {name:<50} {_rate(fn, n):>12,.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
