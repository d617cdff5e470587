"""Real-time runs: the emulated cell and both arm daemons as separate processes (see run.py)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from daemons.scenario import Scenario


def run_realtime(scenarios: Sequence[Scenario], out: Path) -> int:
    """Not yet available: needs the puck and Galil emulators serving their wires."""
    print("wamcell run --realtime: the CAN and Galil emulators are not in this build yet")
    return 2
