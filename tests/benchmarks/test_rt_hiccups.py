"""``benchmarks/rt_hiccups.py``: the probe counts the CPU time taken from it and refuses bad
arguments (its figures are the machine's, printed by the benchmark, never asserted)."""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import pytest

# benchmarks/ is not a package: imported by name from its folder
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
try:
    import rt_hiccups as hiccups  # type: ignore[import-not-found]
finally:
    sys.path.pop(0)


class _Out:
    def __init__(self) -> None:
        self.items: list[dict[str, object]] = []

    def put(self, item: dict[str, object]) -> None:
        self.items.append(item)


def _run_probe(monkeypatch: pytest.MonkeyPatch, clock: object) -> dict[str, object]:
    monkeypatch.setattr(hiccups.os, "sched_setaffinity", lambda *_: None)
    monkeypatch.setattr(hiccups.time, "monotonic", clock)
    monkeypatch.setattr(hiccups.time, "sleep", lambda s: None)
    out = _Out()
    hiccups.probe(0, hiccups.Settings(0.02, 0.5, 0.002, "other"), out)
    assert len(out.items) == 1
    return out.items[0]


def test_a_gap_in_the_clock_is_counted_by_its_length(monkeypatch: pytest.MonkeyPatch) -> None:
    """A scripted clock: 10 µs steps, one 30 ms jump inside a busy stretch -- the probe must
    count exactly one gap over 20 ms and report it as the longest."""
    state = {"t": 0.0, "n": 0}

    def clock() -> float:
        state["n"] += 1
        state["t"] += 0.030 if state["n"] == 50 else 1e-5
        return state["t"]

    r = _run_probe(monkeypatch, clock)
    assert r["gaps_20ms"] == 1 and r["gaps_5ms"] == 1 and r["gaps_1ms"] == 1
    assert 29.9 < float(r["longest_gap_ms"]) < 30.1  # type: ignore[arg-type]


def test_a_smooth_clock_shows_no_gap(monkeypatch: pytest.MonkeyPatch) -> None:
    state = {"t": 0.0}

    def clock() -> float:
        state["t"] += 1e-5
        return state["t"]

    r = _run_probe(monkeypatch, clock)
    assert r["gaps_0.2ms"] == 0 and r["longest_gap_ms"] == 0.0 and r["late_wakeups"] == 0


@pytest.mark.parametrize("args", [["--duty", "1"], ["--duty", "0"], ["--seconds", "0"],
                                  ["--period-ms", "-1"]])
def test_bad_arguments_are_refused(args: list[str]) -> None:
    with pytest.raises(SystemExit) as e:
        hiccups.main(args)
    assert e.value.code == 2


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_a_real_short_run_prints_every_cpu(capsys: pytest.CaptureFixture[str]) -> None:
    cpus = sorted(os.sched_getaffinity(0))[:1]
    t0 = time.monotonic()
    assert hiccups.main(["--seconds", "0.2", "--policy", "other", "--cpus", ",".join(map(str, cpus))]) == 0
    assert time.monotonic() - t0 < 30
    out = capsys.readouterr().out
    assert f'"cpu": {cpus[0]}' in out and "steal_s=" in out and "load_after=" in out
    assert mp.active_children() == []
