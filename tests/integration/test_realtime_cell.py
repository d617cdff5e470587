"""The insertion in real time: the emulated cell and both arm daemons as separate processes,
meeting over socketcand (CAN), TCP (Galil) and zenoh (the ring) on 127.0.0.1 (slow).

Reports the cycle statistics of both daemons. These 2-core machines are shared, so 500 Hz
cannot be held by three Python processes (nor, under load, 200 Hz: replies come late, the
safety puck or the driver then stops an arm); the run uses 200 Hz and asserts that every part
came up over its real transport, both control loops ran, and both daemons ended in a defined
state (idle after a graceful stop, or a fault that says why) with their statistics written.
"""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

import pytest

from daemons.realtime import at_period, run_cell
from daemons.scenario import load_named

pytestmark = [pytest.mark.slow, pytest.mark.integration, pytest.mark.timeout(600)]


def test_insertion_across_processes_reports_cycle_statistics(tmp_path: Path) -> None:
    sc = at_period(load_named("insertion"), tmp_path, 0.005)
    summary = asyncio.run(run_cell(sc, tmp_path, sink=sys.stdout))
    print("\ncycle statistics (real time, 3 processes, 200 Hz):")
    for side, loop in summary["loop"].items():
        print(f"  {side}: " + " ".join(f"{k}={v:.0f}" if isinstance(v, float) else f"{k}={v}"
                                       for k, v in loop.items()))
    assert set(summary["loop"]) == {"left", "right"}
    for side in ("left", "right"):
        result = json.loads((tmp_path / f"{side}-result.json").read_text())
        assert result["state"] in ("IDLE", "FAULT") and (result["state"] == "IDLE" or result["reason"])
        assert result["loop"]["cycles"] > 0  # start-up (homing, pucks) done, the control loop ran
        assert (tmp_path / f"can-{side}.log").stat().st_size > 0  # candump of the real traffic
    assert (tmp_path / "summary.json").exists() and (tmp_path / "truth.mcap").stat().st_size > 0
