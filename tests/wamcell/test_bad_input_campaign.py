"""Issue 17: the hostile-input campaign (``benchmarks/fuzz_campaign.py``) can fail. A few hundred
inputs per target find nothing on today's code, and a bug planted in a codec or behind a front
end's catch-all is counted -- a crash, an internal error or a hang -- so a zero in the campaign's
table means the inputs reached the code and it held."""

from __future__ import annotations

import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest


@pytest.fixture(scope="module")
def fc() -> ModuleType:
    """benchmarks/fuzz_campaign.py, imported by name (benchmarks/ is not a package)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        import fuzz_campaign  # type: ignore[import-not-found]
    finally:
        sys.path.pop(0)
    mod: ModuleType = fuzz_campaign
    return mod


def _target(fc: ModuleType, name: str) -> Any:
    return next(t for t in fc._targets() if t[0] == name)


@pytest.mark.parametrize("name", ["codec:socketcand", "codec:dmc", "codec:puck", "codec:ring",
                                  "front:socketcand", "front:dmc", "front:control"])
def test_a_short_campaign_finds_nothing_on_todays_code(fc: ModuleType, name: str) -> None:
    t = fc.run_target(_target(fc, name), n=300, hang_s=1.0, seed=1, budget_s=120.0)
    assert t.tried == 300
    assert (t.crashes, t.internal, t.hangs) == (0, 0, 0), t.first


def test_a_planted_codec_crash_is_counted(fc: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    from shm_ring import record

    real = record.decode

    def buggy(data: bytes) -> Any:
        if len(data) == record.RECORD_SIZE and data[8] == 0:  # a valid-CRC record of node 0
            raise IndexError("planted")
        return real(data)

    monkeypatch.setattr(record, "decode", buggy)
    t = fc.run_target(_target(fc, "codec:ring"), n=400, hang_s=1.0, seed=1, budget_s=120.0)
    assert t.crashes > 0 and "IndexError: planted" in t.first[0]


def test_a_bug_behind_the_galil_catch_all_is_an_internal_error(fc: ModuleType,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    from emulators.galil1816.device import Galil1816

    real = Galil1816.run_command  # every command of every serve path runs through it

    def buggy(self: Galil1816, text: str) -> Any:
        if text.startswith("TP"):
            raise ZeroDivisionError("planted")
        return real(self, text)

    monkeypatch.setattr(Galil1816, "run_command", buggy)
    t = fc.run_target(_target(fc, "front:dmc"), n=300, hang_s=1.0, seed=1, budget_s=120.0)
    assert t.crashes == 0 and t.internal > 0  # the connection survives; the bug is still counted


def test_a_state_breaking_control_request_is_a_crash(fc: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    """What main did with ``place nan``: the request was taken, and ``state`` failed afterwards."""
    from emulators.wam_puck import bus, control

    real = bus.WamBusEmulator.state
    real_parse = control.parse_request
    broken = [False]

    def state(self: Any) -> Any:
        if broken[0]:
            raise ValueError("cannot convert float NaN to integer")
        return real(self)

    def mark(line: str) -> Any:
        if "place" in line:
            broken[0] = True
        return real_parse(line)

    monkeypatch.setattr(bus.WamBusEmulator, "state", state)
    monkeypatch.setattr(control, "parse_request", mark)
    t = fc.run_target(_target(fc, "front:control"), n=200, hang_s=1.0, seed=1, budget_s=120.0)
    assert t.crashes > 0 and any("state after the input fails" in line for line in t.first), t.first


def test_an_input_that_never_returns_is_a_hang(fc: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    import time

    from shm_ring import record

    real = record.decode
    calls = [0]

    def slow(data: bytes) -> Any:
        calls[0] += 1
        if calls[0] == 20:  # one input, past the warm-up
            t_end = time.thread_time() + 0.3
            while time.thread_time() < t_end:  # CPU, as a parser stuck in a loop would spend it
                pass
        return real(data)

    monkeypatch.setattr(record, "decode", slow)
    t = fc.run_target(_target(fc, "codec:ring"), n=50, hang_s=0.1, seed=1, budget_s=60.0)
    assert t.hangs == 1


def test_a_galil_trip_point_that_waits_out_a_jog_is_a_long_wait_not_a_hang(
        fc: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    """An AM during a jog holds its ':' forever on a DMC too: the harness bounds it in simulated
    time, counts it as slow, and stops the motion as a host would."""
    monkeypatch.setattr(fc, "SIM_WAIT_CAP_S", 2.0)  # simulated s (the campaign's: 120)
    run = fc.front_dmc()
    outcomes: list[Any] = []
    run([b"SH", b"JG 500", b"BG", b"AM", b"TP"], lambda d, o: outcomes.append(o))
    assert outcomes[3] == fc.LONG_WAIT
    assert not any(isinstance(o, BaseException) for o in outcomes)
