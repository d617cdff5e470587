"""Each bit-identical fast path of the sim against its plain form: µs per call, both forms.

    python benchmarks/sim_fast_paths.py [--n N]

* the corner's wrench with the pipe in the corner (4 points touching), and its report read
  once per control cycle (every 4th substep), against the plain form kept in
  ``tests/emulators/test_sim_speed_fast_paths.py`` (array masks, ``np.cross``, a report per
  substep);
* the telemetry's Jacobian axis conditioning against ``conditioning(j).axis``;
* ``SimClock.now`` (and the bus's ``LoopTime``) against ``asyncio.get_running_loop().time()``;
* the bus's frame re-stamp against ``CanFrame(id, data, t)``.

Prints one line per path with the load average; best of 5 repeats of ``--n`` calls each.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def best_us(fn: Callable[[], object], n: int) -> float:
    return min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6


def _plain_corner_class() -> type:
    """The plain corner the fast-path test keeps (tests/emulators is not a package)."""
    sys.path.insert(0, str(ROOT / "tests" / "emulators"))
    from test_sim_speed_fast_paths import _PlainCorner  # type: ignore[import-not-found]

    return _PlainCorner  # type: ignore[no-any-return]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000, help="calls per repeat")
    args = ap.parse_args(argv)
    n = args.n

    import numpy as np
    import pinocchio as pin

    from controller.manipulability import axis_conditioning, conditioning
    from controller.model import wam7
    from emulators.plant.config import CornerConfig
    from emulators.plant.contact import Corner
    from emulators.plant.geometry import axis_points
    from wamcell.clock import LoopTime, SimClock, run_sim
    from wamcell.protocols.frame import CanFrame

    a, b, c = os.getloadavg()
    print(f"load_before={a:.2f} {b:.2f} {c:.2f}")
    rows: list[tuple[str, float, float]] = []

    r = 0.0637 / 2
    cfg = CornerConfig(position=(0.0, 0.8 + r, -r))
    args_c = (cfg, (0.0, 0.0, 0.0, 0.01), axis_points("x", 1.2, 0.0, 5), r, 9.81)
    rot = pin.rpy.rpyToMatrix(0.01, 0.02, 0.005)
    center = np.array([0.1, 0.8 - 0.001, -0.0005])
    v, w = np.array([0.01, 0.02, -0.01]), np.array([0.1, -0.05, 0.02])

    def per_cycle(body: Corner) -> Callable[[], object]:
        def go() -> object:
            for _ in range(4):  # four 0.5 ms substeps, then the truth record reads the report
                body.wrench(rot, center, v, w)
            return body.report
        return go

    fast, plain = Corner(*args_c, h_over_m=0.002), _plain_corner_class()(*args_c, h_over_m=0.002)
    fast.wrench(rot, center, v, w)
    assert fast.report.points == 4
    rows.append(("corner wrench x4 + report (one 2 ms cycle)", best_us(per_cycle(plain), n // 4),
                 best_us(per_cycle(fast), n // 4)))

    wam = wam7()
    j = wam.jacobian(np.array([0.1, -0.8, 0.2, 1.6, -0.1, 0.4, 0.3]))
    rows.append(("J axis conditioning (telemetry 'manip')", best_us(lambda: conditioning(j).axis, n),
                 best_us(lambda: axis_conditioning(j), n)))

    async def clocks() -> tuple[float, float, float]:
        clock, lt = SimClock(), LoopTime()
        return (best_us(lambda: asyncio.get_running_loop().time(), n * 10),
                best_us(clock.now, n * 10), best_us(lt, n * 10))

    plain_t, sim_t, lt_t = run_sim(clocks())
    rows.append(("SimClock.now", plain_t, sim_t))
    rows.append(("MemoryBus time (LoopTime)", plain_t, lt_t))

    frame = CanFrame(0x401, b"\x01\x02\x03\x04", 0.0)
    rows.append(("bus frame re-stamp", best_us(lambda: CanFrame(frame.can_id, frame.data, 1.0), n * 10),
                 best_us(lambda: frame.restamped(1.0), n * 10)))

    print(f"{'path':<44}{'plain µs':>10}{'fast µs':>10}{'ratio':>8}")
    for name, p, f in rows:
        print(f"{name:<44}{p:>10.3f}{f:>10.3f}{p / f:>8.2f}")
    a, b, c = os.getloadavg()
    print(f"load_after={a:.2f} {b:.2f} {c:.2f}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
