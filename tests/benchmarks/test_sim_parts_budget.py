"""``benchmarks/sim_parts.py``'s CPU budget: each part goes to the process it runs in under
``--realtime``, the timers' own cost comes off each part, and the sum is the lower bound
printed as ``cores_needed_lower_bound=`` (figures are the benchmark's to print, never asserted)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
try:
    import sim_parts  # type: ignore[import-not-found]
finally:
    sys.path.pop(0)


def test_parts_go_to_their_process_less_the_timer_cost() -> None:
    us = {"plant substeps": 700.0, "puck emulator": 1100.0, "law": 900.0, "ring": 400.0,
          "links (memory bus/stream)": 390.0, "unknown part": 5000.0}
    calls = {"plant substeps": 3.0, "puck emulator": 28.0, "law": 2.0, "ring": 4.0}
    need = sim_parts.budget(us, calls, overhead_us=1.0, period_us=2000.0)
    assert need["cell"] == pytest.approx((697.0 + 1072.0) / 2000.0)
    assert need["daemons"] == pytest.approx((898.0 + 396.0) / 2000.0)
    assert need["total"] == pytest.approx(need["cell"] + need["daemons"])


def test_a_part_cheaper_than_its_timers_counts_zero_not_negative() -> None:
    need = sim_parts.budget({"truth": 5.0}, {"truth": 10.0}, overhead_us=1.0, period_us=2000.0)
    assert need == {"cell": 0.0, "daemons": 0.0, "total": 0.0}


def test_every_part_of_the_cell_and_of_the_daemons_is_placed() -> None:
    # the instrument table's parts, but the in-memory links, have a real-time process
    placed = set(sim_parts.PROCESS)
    assert {"plant substeps", "truth", "puck emulator", "galil emulator"} <= placed
    assert {"law", "puck driver", "rail driver", "ring", "telemetry",
            "daemon cycle (rest of)", "estimator (Kalman)"} <= placed
    assert "links (memory bus/stream)" not in placed
    assert set(sim_parts.PROCESS.values()) == {"cell", "daemons"}


def test_the_timer_probe_measures_a_positive_cost_and_leaves_no_trace() -> None:
    before = dict(sim_parts.T.total)
    cost = sim_parts.timer_overhead_us(n=20_000)
    assert 0.0 < cost < 100.0
    assert sim_parts.T.total == before
