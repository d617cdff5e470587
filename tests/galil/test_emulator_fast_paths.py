"""The Galil emulator's per-sample fast paths give the plain forms' results, bit for bit.

* :meth:`Axis.sample` (the rail read once, a Move stepped through ``Move.advance``, the faults
  snapshot renewed only when they change) against the sample as first written, kept here as
  the reference, through homing, PT tracking, a jog, a stop, limits and faults;
* :meth:`Galil1816.run` on simulated time (loop callbacks) against the task that slept between
  samples: the same events in the same order, seen by callbacks and tasks at the same times.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from emulators.galil1816 import device as device_module
from emulators.galil1816.axis import Axis
from emulators.galil1816.device import EmulatorConfig, Galil1816
from emulators.galil1816.motions import SampleIO
from wamcell.clock import Clock, SimClock, run_sim
from wamcell.protocols.galil import StopCode


class _PlainAxis(Axis):
    """The sample as first written: the rail read by every method that needs it, a SampleIO
    and a Step for every mode."""

    def sample(self) -> None:
        raw_before = self._raw
        if not self.faults.encoder_stuck:
            self._raw = self.geometry.counts(self.rail.position())
        index_raw = None if self.faults.encoder_stuck else self.geometry.index_crossed(raw_before, self._raw)
        if self._ce_scale == 1.0:
            self.tp = self._raw + self.offset
        else:
            self.tp = self._encode(self._raw) + self.offset
            index_raw = None if index_raw is None else self._encode(index_raw)
        if self.faults.amplifier and self.motor_on:
            self._motor_off(StopCode.AMPLIFIER_FAULT)
        self._supervise_limits(self.rail.position())
        if self.motion is not None:
            io = SampleIO(self.tp, self.home_input(), None if index_raw is None else index_raw + self.offset,
                          self.settings, self.dt)
            step = self.motion.step(io, self.rp, self.rv)
            if step.define_zero_at is not None:
                self._shift(step.define_zero_at)
            self.rp, self.rv = step.rp, step.rv
            if self.rv:
                self.last_dir = 1 if self.rv > 0 else -1
            if step.done is not None:
                self._finish(step.done)
        if self._ref is not None or (self.motion is not None and self.settings["IT"] < 1.0):
            self._smooth()
        self._servo()
        self._history.append(self.tp)


class _PlainDevice(Galil1816):
    """A fresh faults snapshot at every sample, as first written."""

    def sample(self) -> None:
        self.axis.faults = self._axis_faults()
        self.axis.sample()
        if self.sled is not None:
            self.sled.step(self.axis.dt)
        self.samples += 1


def _snapshot(dev: Galil1816) -> tuple[Any, ...]:
    ax = dev.axis
    assert dev.sled is not None
    return (ax.tp, ax.rp, ax.rv, ax.sc, ax.volts, ax.motor_on, ax._integral, ax._e_prev, ax.last_dir,
            ax.offset, ax.error_flag, ax.pa_reg, ax.last_stop, None if ax.motion is None else ax.motion.kind,
            ax._ref, tuple(ax._history), dev.sled.position(), dev.sled.velocity(), dev.samples)


#: (samples to run, then: a command's text, or a fault (name, value))
_SCRIPT: list[tuple[int, str | tuple[str, object]]] = [
    (5, "SP 30000"), (0, "HV 800"), (0, "HM"), (0, "BG"), (4000, "IT 0.3"), (0, "SP 100000"),
    (0, "PT 1"), (0, "PA 20000"), (300, "ER 200"),
    *[(2, f"PA {20000 + 37 * k * (-1) ** (k // 40)}") for k in range(300)],
    (2, ("forward_limit", True)), (50, "PA 60000"), (200, ("forward_limit", False)), (0, "PA 60000"),
    (400, "ST"), (600, "IT 1"), (0, "JG -150000"), (0, "BG"), (2500, "ST"), (300, "JG 15000"),
    (0, "FI"), (0, "BG"), (3000, "PR 5000"), (0, "BG"), (200, ("encoder_stuck", True)),
    (0, "OE 1"), (0, "ER 50"), (0, "PR 20000"), (0, "BG"), (500, ("encoder_stuck", False)),
    (0, "OE 0"), (0, "ER 30000"), (0, "SH"), (0, "PR -3000"), (0, "BG"), (100, ("amplifier", True)),
    (300, ("amplifier", False)), (0, "SH"), (0, "CE 2"), (0, "PR 100"), (0, "BG"), (400, "AB"),
]


def test_the_sample_fast_paths_are_the_plain_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    async def main() -> tuple[int, set[str]]:
        fast = Galil1816(SimClock(), EmulatorConfig(start_m=0.05))
        with monkeypatch.context() as m:
            m.setattr(device_module, "Axis", _PlainAxis)
            plain = _PlainDevice(SimClock(), EmulatorConfig(start_m=0.05))
        assert type(plain.axis) is _PlainAxis and type(fast.axis) is Axis
        compared, kinds, codes = 0, set(), set()
        for samples, action in _SCRIPT:
            for _ in range(samples):
                fast.sample()
                plain.sample()
                assert _snapshot(fast) == _snapshot(plain), (compared, action)
                compared += 1
                kinds.add(str(_snapshot(plain)[13]))
                codes.add(plain.axis.sc)
            for dev in (fast, plain):
                if isinstance(action, tuple):
                    dev.set_fault(*action)
                else:
                    dev.interpreter.run_text(action)
            assert (fast.interpreter.g.tc, _snapshot(fast)) == (plain.interpreter.g.tc, _snapshot(plain))
        return compared, kinds, codes

    compared, kinds, codes = run_sim(main())
    assert compared > 10000
    assert {"home", "move", "stop", "jog", "find_index", "None"} <= kinds  # every mode the script runs
    assert {StopCode.REVERSE_LIMIT, StopCode.OFF_ON_ERROR, StopCode.AMPLIFIER_FAULT, StopCode.HOMED} <= codes


class _RecordingRail:
    """A RailAxis that logs every read and force with the loop's time and the device's samples."""

    def __init__(self, log: list[tuple[Any, ...]], samples: Callable[[], int]) -> None:
        self.log, self.samples, self.x = log, samples, 0.0

    def position(self) -> float:
        self.x += 1e-5
        return self.x

    def velocity(self) -> float:
        return 0.0

    def set_force(self, force: float) -> None:
        self.log.append(("force", asyncio.get_running_loop().time(), self.samples(), force))


class _TaskClock:
    """The simulated clock behind a type that is not SimClock: the device runs its task loop."""

    def __init__(self) -> None:
        self._clock = SimClock()

    def now(self) -> float:
        return self._clock.now()

    async def sleep_until(self, t: float) -> None:
        await self._clock.sleep_until(t)


def _trace(clock: Clock) -> tuple[list[tuple[Any, ...]], int]:
    async def main() -> tuple[list[tuple[Any, ...]], int]:
        loop = asyncio.get_running_loop()
        log: list[tuple[Any, ...]] = []
        dev: Galil1816

        def samples() -> int:
            return dev.samples

        dev = Galil1816(clock, rail=_RecordingRail(log, samples))  # type: ignore[arg-type]
        t0 = clock.now()

        def seen(tag: str) -> None:  # a plain callback at a sample's time: before or after it?
            log.append((tag, loop.time(), dev.samples, dev.axis.tp))

        async def peer() -> None:  # a task at the samples' times (the same sums), and between
            t = t0
            for k in range(60):
                t += 0.001 if k % 3 else 0.0005
                await clock.sleep_until(t)
                log.append(("task", loop.time(), dev.samples, dev.interpreter.run_text("TPX")))
                await asyncio.sleep(0)
                log.append(("task+1", loop.time(), dev.samples))

        servo = asyncio.ensure_future(dev.run())
        t = t0
        for _ in range(40):
            t += 0.001
            loop.call_at(t, seen, "timer")
        other = asyncio.ensure_future(peer())
        await asyncio.sleep(0.0305)
        servo.cancel()
        log.append(("cancelled", loop.time(), dev.samples))
        await other
        await asyncio.gather(servo, return_exceptions=True)
        return log, dev.samples

    return run_sim(main(), start=3.0)


def test_the_callback_run_is_the_task_run() -> None:
    fast, fast_n = _trace(SimClock())
    plain, plain_n = _trace(_TaskClock())
    assert fast == plain
    assert fast_n == plain_n == 31  # 0 ms .. 30 ms, none after the cancel
    forces = [e for e in plain if e[0] == "force"]
    assert len(forces) == 31 and any(e[0] == "timer" and e[2] < 40 for e in plain)
    assert len({e[1] for e in forces}) == 31 and np.all(np.diff([e[1] for e in forces]) > 0)


def test_an_error_in_a_sample_ends_the_run_on_callbacks() -> None:
    class Broken(_RecordingRail):
        def set_force(self, force: float) -> None:
            raise RuntimeError("the plant is gone")

    async def main() -> None:
        dev = Galil1816(SimClock(), rail=Broken([], lambda: 0))  # type: ignore[arg-type]
        await asyncio.wait_for(dev.run(), 1.0)

    with pytest.raises(RuntimeError, match="the plant is gone"):
        run_sim(main())


def test_the_readings_table_reads_what_the_plain_readers_did() -> None:
    from emulators.galil1816.interpreter import _READERS, _READINGS

    async def main() -> list[tuple[str, float, float]]:
        dev = Galil1816(SimClock(), EmulatorConfig(start_m=0.05))
        for text in ("SP 30000", "PR 4000", "BG"):
            dev.interpreter.run_text(text)
        out = []
        ax = dev.axis
        plain = {"TP": lambda: ax.tp, "TD": lambda: ax.aux, "TE": lambda: round(ax.te), "RP": lambda: ax.rp,
                 "TV": ax.tv, "TT": lambda: ax.volts, "SC": lambda: ax.sc, "TS": ax.ts}
        assert set(plain) == set(_READERS) == set(_READINGS)
        for _ in range(300):
            dev.sample()
            out += [(m, dev.interpreter._reading(m), float(plain[m]())) for m in plain]
        return out

    readings = run_sim(main())
    assert all(got == want for _, got, want in readings)
    assert len({got for m, got, _ in readings if m == "TP"}) > 100  # it moved
