"""The Galil emulator's per-sample fast paths give the plain forms' results, bit for bit.

* :meth:`Axis.sample` (the rail read once, a Move stepped through ``Move.advance``, the faults
  snapshot renewed only when they change) against the sample as first written, kept here as
  the reference, through homing, PT tracking, a jog, a stop, limits and faults;
* :meth:`Galil1816.run` on simulated time (loop callbacks) against the task that slept between
  samples: the same events in the same order, seen by callbacks and tasks at the same times;
* ``transport.serve``'s commands answered without coroutines against every command through
  ``_answer`` and ``execute``: the same reply bytes at the same simulated times, through trip
  points, refusals, a download, mute and slow replies and a failing command;
* the interpreter's memoised readings and literal fields against ``format_number`` and
  ``coerce(evaluate(...))``;
* the profiler's ``approach`` with ``braking_speed`` and ``ramp`` written out against the
  composition of those two.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from emulators.galil1816 import device as device_module
from emulators.galil1816.axis import DAC_VOLTS_PER_UNIT, Axis
from emulators.galil1816.device import EmulatorConfig, Galil1816
from emulators.galil1816.motions import SampleIO
from wamcell.clock import Clock, SimClock, run_sim
from wamcell.errors import LinkTimeout
from wamcell.protocols.galil import StopCode, encode_reply


class _PlainAxis(Axis):
    """The sample as first written: the rail read by every method that needs it, a SampleIO
    and a Step for every mode, the encoder and the limits through the geometry's methods, the
    servo's settings read where they are used and clamped by min/max."""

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

    def _servo(self) -> None:
        s = self.settings
        e = self.reference - self.tp
        if not self.motor_on:
            self.volts = 0.0
        else:
            il = abs(s["IL"])
            self._integral += e
            i_volts = max(-il, min(il, s["KI"] / 8 * self._integral * DAC_VOLTS_PER_UNIT))
            if s["KI"]:
                self._integral = i_volts / (s["KI"] / 8 * DAC_VOLTS_PER_UNIT)  # anti-windup
            u = (s["KP"] * e + s["KD"] * (e - self._e_prev)) * DAC_VOLTS_PER_UNIT + i_volts + s["OF"]
            self.volts = max(-s["TL"], min(s["TL"], u))
        self._e_prev = e
        force = 0.0 if self.faults.amplifier else self.volts * self.servo.force_per_volt
        self.rail.set_force(force if s["MT"] > 0 else -force)
        self.error_flag = s["ER"] >= 0 and abs(e) > s["ER"]
        if self.error_flag and int(s["OE"]) & 1 and self.motor_on:
            self._motor_off(StopCode.OFF_ON_ERROR)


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


async def _plain_serve(device: Galil1816, stream: Any) -> None:
    """``transport.serve`` as first written: every command through ``_answer``'s coroutine
    (and ``execute``'s)."""
    from emulators.galil1816 import transport
    from wamcell.errors import LinkClosed
    from wamcell.protocols.galil import CommandFramer, encode_reply

    framer = CommandFramer(max_line=device.config.max_line)
    try:
        while True:
            data = await stream.read(4096)
            out = bytearray()
            for n, item in enumerate(framer.feed(data), 1):
                reply = await transport._answer(device, item)
                if reply is not None:
                    out += encode_reply(reply)
                if n % transport.COMMANDS_PER_TURN == 0:
                    await stream.write(bytes(out))
                    out.clear()
                    await asyncio.sleep(0)
            if out:
                await stream.write(bytes(out))
                await asyncio.sleep(0)
    except LinkClosed:
        return


#: a host's lines, with the faults set before each: plain commands, refusals, a trip point
#: (WT, AM: a Wait), a download, an over-long line, a command that fails inside, muted and
#: delayed replies
_LINES: list[tuple[bytes, dict[str, object]]] = [
    (b"TPX;PA 1000\r", {}), (b"SP 30000;PR 4000;BG;TPX;TEX;RPX\r", {}), (b"WT 7;TPX;AM;TPX\r", {}),
    (b"XYZ;PA 99999999999;TC1\r", {}), (b"TPX;PA 1000\r", {"mute": True}),
    (b"TPX;PA 1000\r", {"mute": False, "slow_reply_s": 0.003}), (b"TPX;WT 2;TPX\r", {"slow_reply_s": 0.0}),
    (b"DL\r#A\r\\\r", {}), (b"MG " + b"1" * 100 + b"\r", {}), (b"PT 1;PA 5000;TPX;PA 5000;TPX\r", {}),
    (b"TPX;PA 5000\r" * 3, {}), (b"MG _TPA, _BGA\r", {}), (b"TPX;PA 5000\r", {"boom": True}),
]


def _served(plain: bool) -> list[tuple[float, bytes]]:
    from emulators.galil1816 import transport
    from wamcell.links.memory import memory_stream_pair

    async def main() -> list[tuple[float, bytes]]:
        device = Galil1816(SimClock(), EmulatorConfig(start_m=0.05))
        host, end = memory_stream_pair("galil")
        tasks = [asyncio.ensure_future(device.run()),
                 asyncio.ensure_future((_plain_serve if plain else transport.serve)(device, end))]
        loop = asyncio.get_running_loop()
        got: list[tuple[float, bytes]] = []
        interpreter_run = device.interpreter.run_text
        for line, faults in _LINES:
            for name, value in faults.items():
                if name == "boom":  # a bug inside a command: '?' and one log line
                    def boom(text: str) -> object:
                        raise RuntimeError("boom")
                    device.interpreter.run_text = boom  # type: ignore[method-assign,assignment]
                else:
                    device.set_fault(name, value)
            await host.write(line)
            quiet = 0
            while quiet < 30 or device.axis.moving:  # every reply with the time it arrived
                await asyncio.sleep(0.001)
                quiet += 1
                with contextlib.suppress(LinkTimeout):
                    got.append((loop.time(), await host.read(timeout=0.0005)))
                    quiet = 0
            got.append((loop.time(), b"|"))  # the line's replies end here
            device.interpreter.run_text = interpreter_run  # type: ignore[method-assign]
        await host.aclose()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        return got

    return run_sim(main())


def test_the_served_fast_path_is_the_plain_serve() -> None:
    fast, plain = _served(plain=False), _served(plain=True)
    assert fast == plain
    data = b"".join(d for _, d in fast)
    assert b"?" in data and data.count(b":") > 20 and len({t for t, _ in fast}) > 10


def test_the_memoised_readings_and_literal_fields_are_the_plain_ones() -> None:
    from emulators.galil1816.interpreter import _formatted, _number_field
    from wamcell.protocols.galil import COMMANDS, Data, NumberFormat, coerce, evaluate, format_number
    from wamcell.protocols.galil.expr import Num

    formats = [NumberFormat(10, 0), NumberFormat(4, 2), NumberFormat(2, 0), NumberFormat(10, 4)]
    for value in (0.0, -0.0, 1.0, -1.0, 314500.0, -2.5, 1e12, float("nan"), float("inf")):
        for fmt in formats:
            for lz in (False, True):
                for _ in range(2):  # the miss, then the hit
                    assert _formatted(value, fmt, lz) == Data(format_number(value, fmt, leading_zeros=lz))
    for name in ("PA", "SP", "AC", "KP", "ER"):
        spec = COMMANDS[name].fields[0]
        for v in (0.0, -0.0, 1.0, 3.3, -7.0, 20000.0, 1e9, 1e12, -1e12):
            for _ in range(2):
                try:
                    want: float | str = coerce(spec, evaluate(Num(v), None))  # type: ignore[arg-type]
                except Exception as exc:
                    want = repr(exc)
                try:
                    got: float | str = _number_field(spec, Num(v))
                except Exception as exc:
                    got = repr(exc)
                assert got == want and str(got) == str(want), (name, v)

    async def main() -> list[tuple[str, int, bytes]]:
        dev = Galil1816(SimClock(), EmulatorConfig(start_m=0.05))
        out = []
        for text in ("PF 4.2", "TPX", "LZ 0", "TPX", "PF 10.0", "LZ 1", "PA 99999999999", "TC", "DP -5",
                     "TPX", "TEX", "TDX", "SCX", "PA -0", "SP 30000", "PR 4000", "BG", *["TPX"] * 20,
                     "PA 7", "PT 1", "PA 7", *["TPX"] * 20):
            for _ in range(7):
                dev.sample()
            reply = await dev.execute(text)
            out.append((text, dev.interpreter.g.tc, b"" if reply is None else encode_reply(reply)))
        return out

    from emulators.galil1816 import interpreter

    got = run_sim(main())
    with pytest.MonkeyPatch.context() as m:  # the plain functions, without their memos
        m.setattr(interpreter, "_formatted", _formatted.__wrapped__)
        m.setattr(interpreter, "_number_field", _number_field.__wrapped__)
        assert got == run_sim(main())
    assert got[:9] == [("PF 4.2", 0, b":"), ("TPX", 0, b" 0.00\r\n:"), ("LZ 0", 0, b":"),
                       ("TPX", 0, b"0000.00\r\n:"), ("PF 10.0", 0, b":"), ("LZ 1", 0, b":"),
                       ("PA 99999999999", 6, b"?"), ("TC", 0, b" 6\r\n:"), ("DP -5", 0, b":")]
    assert ("TPX", 0, b" -5\r\n:") in got and len({r for t, _, r in got if t == "TPX"}) > 20


def _plain_approach(p: float, v: float, target: float, *, vmax: float, acc: float, dec: float,
                    dt: float) -> tuple[float, float, bool]:
    """``profiler.approach`` as first written, through ``braking_speed`` and ``ramp``."""
    from emulators.galil1816.profiler import _EPS, braking_speed, ramp

    d = target - p
    if abs(d) <= _EPS and abs(v) <= dec * dt + _EPS:
        return target, 0.0, True
    v_des = math.copysign(min(vmax, braking_speed(d, dec, dt)), d) if abs(d) > _EPS else 0.0
    v_new = ramp(v, v_des, acc, dec, dt)
    step = v_new * dt
    if v_new * d > 0 and abs(step) >= abs(d) - _EPS and abs(v_new) <= dec * dt + _EPS:
        return target, v_new, False
    return p + step, v_new, False


def test_the_written_out_approach_is_the_plain_one() -> None:
    import random

    from emulators.galil1816.profiler import approach

    rng = random.Random(7)
    special = [0.0, -0.0, 1e-10, -1e-10, 1e-9, 0.5, 1.0, 100000.0, -100000.0]
    outcomes = set()
    for _ in range(200_000):
        p = rng.choice([rng.uniform(-1e6, 1e6), float(rng.randint(-5, 5)), rng.choice(special)])
        target = p + rng.choice([rng.uniform(-3e4, 3e4), rng.uniform(-3, 3), rng.choice(special)])
        v = rng.choice([rng.uniform(-2e5, 2e5), rng.uniform(-300, 300), rng.choice(special)])
        kw = {"vmax": rng.choice([100000.0, 2000.0, 256.0, 0.0]), "acc": rng.choice([256000.0, 1024.0]),
              "dec": rng.choice([256000.0, 1024.0, 2048.0]), "dt": rng.choice([0.001, 0.0005, 0.002])}
        got, want = approach(p, v, target, **kw), _plain_approach(p, v, target, **kw)
        signs = [math.copysign(1, x) for x in got[:2]], [math.copysign(1, x) for x in want[:2]]
        assert got == want and signs[0] == signs[1]
        outcomes.add((want[2], want[0] == target, want[1] == 0.0, abs(want[1]) < abs(v), v * target < 0))
    assert len(outcomes) >= 8  # arrived, landing, stopped, braking, speeding up, toward and away
