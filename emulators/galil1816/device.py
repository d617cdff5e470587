"""The emulated DMC-1816: axis + interpreter + time + faults, and the in-process control API.

Time. The servo runs at the TM sample time on the device's :class:`~wamcell.clock.Clock`.
With its own sled (the stand-in, ``own_physics``) the device catches up in exact samples
whenever it is touched -- before each command and every ``background_period_s`` -- stepping
axis and sled in lockstep, so results do not depend on when the event loop wakes and runs on
simulated time bit-for-bit. When the plant owns the physics (``rail=`` a plant's RailAxis),
:meth:`run` samples once per TM at the sample's own time on the clock and nothing here steps
the sled (the plant does); commands then see the state of the last sample. An owner that
steps the plant itself and lets it fall behind its clock (the real-time cell's pacer) takes
the samples on the plant's time instead (:meth:`Galil1816.sample_until`).

Control API (for tests, the REPL, the control port)::

    dev.state()                         -> RailState snapshot (TP, RP, SC, sled x/v/force ...)
    dev.faults                          -> Faults (mutable): amplifier, encoder_stuck,
                                           forward_limit, reverse_limit, slow_reply_s, mute,
                                           refuse_connections
    dev.set_fault(name, value)          same, by name, with checking (ConfigError on typos)
    dev.disconnect_all()                drop every client connection (a fault)
    dev.push(newtons)                   external force on the stand-in sled
    dev.place(x_m)                      put the stand-in sled somewhere, at rest
"""

from __future__ import annotations

import asyncio
import contextvars
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from emulators.galil1816.axis import FACTORY, Axis, AxisFaults, ServoParams
from emulators.galil1816.geometry import TrackGeometry
from emulators.galil1816.interpreter import Globals, Identity, Interpreter, Wait
from emulators.galil1816.sled import Sled, SledParams
from emulators.physics import RailAxis
from wamcell.clock import Clock, every
from wamcell.errors import ConfigError, LinkClosed
from wamcell.protocols.galil import OK, Download, ErrorCode, Reply, StopCode

#: set by a transport for the command it is answering: whether that command's client has gone.
#: A trip point (WT, AM, MC) that holds its ':' ends when its client leaves, so a client that
#: disconnects mid-wait (an AM during a jog waits forever) does not keep its session, and its
#: place under ``max_clients``, for good (issue 17: found by the socket campaign).
CLIENT_GONE: contextvars.ContextVar[Callable[[], bool] | None] = contextvars.ContextVar(
    "galil1816_client_gone", default=None)
#: how often a trip point looks whether its client is still there, s of device time
GONE_POLL_S = 0.5

#: The rail's tuning as burned into the controller (the thesis gives no gains; these make the
#: stand-in sled a well-damped "high stiffness" servo: ~460 kN/m, damping ratio ~0.55; a
#: little KI pulls the last counts of Coulomb-friction dead band to TE = 0 within ~1 s).
RAIL_TUNING: Mapping[str, float] = {"KP": 30.0, "KD": 600.0, "KI": 1.0, "IL": 2.0}


#: With external physics, how many samples late the servo loop may run before skipping ahead.
MAX_BEHIND = 10
#: :meth:`Galil1816.sample_until`: a sample due this close after the plant's time is due, s
#: (sums of TM against multiples of the plant's substep)
SAMPLE_TOLERANCE_S = 1e-9


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Everything that shapes one emulated controller and its rail."""

    revision: str = "DMC1816 Rev 1.1a"
    serial: int = 1816
    burned: Mapping[str, float] = field(default_factory=lambda: dict(RAIL_TUNING))
    geometry: TrackGeometry = field(default_factory=TrackGeometry)
    sled: SledParams = field(default_factory=SledParams)
    servo: ServoParams = field(default_factory=ServoParams)
    start_m: float = 1.0  # where the stand-in sled sits at power-up
    reply_latency_s: float = 0.0  # added before every reply (real hardware: ~ms)
    background_period_s: float = 0.005
    max_line: int = 80
    faults: Faults | None = None  # initial faults
    #: TCP server limits (issue 17 "fair servers"): at most ``max_clients`` connections at once
    #: (a DMC-41x3 has 8 Ethernet handles, ref §5.19; more are closed at once, logged); a client
    #: silent for ``idle_timeout_s`` is closed (0 = never); one whose unread replies exceed
    #: ``max_output_bytes`` is dropped (logged).
    max_clients: int = 8
    idle_timeout_s: float = 600.0
    max_output_bytes: int = 262144

    def __post_init__(self) -> None:
        if self.max_clients < 1 or self.max_output_bytes < 1024 or not 0 <= self.idle_timeout_s < math.inf:
            raise ConfigError(
                f"server limits max_clients={self.max_clients} idle_timeout_s={self.idle_timeout_s} "
                f"max_output_bytes={self.max_output_bytes} (expected >= 1, finite >= 0 s, >= 1024 bytes)",
                key="emulator", expected="max_clients >= 1, idle_timeout_s finite >= 0, max_output >= 1024")
        unknown = set(self.burned) - set(FACTORY)
        if unknown:
            raise ConfigError(f"burned settings {sorted(unknown)} are not axis settings",
                              key="burned", value=sorted(unknown), expected=f"some of {sorted(FACTORY)}")


@dataclass
class Faults:
    """Injectable faults; change them at any time (they act from the next sample/reply)."""

    amplifier: bool = False  # amplifier disabled: no force, motor off, SC 15
    encoder_stuck: bool = False  # TP frozen; the sled still moves
    forward_limit: bool = False  # forward limit switch reads active
    reverse_limit: bool = False
    slow_reply_s: float = 0.0  # extra delay before each reply
    mute: bool = False  # execute commands but send no reply (the host times out)
    refuse_connections: bool = False  # close new connections at once


@dataclass(frozen=True, slots=True)
class RailState:
    """A snapshot for tests, the REPL and the control port (controller units and SI)."""

    time_s: float
    samples: int
    tp: int
    rp: float
    te: float
    rv: float
    sc: int
    moving: bool
    motor_on: bool
    pt: bool
    motion: str
    volts: float
    x_m: float
    v_mps: float
    force_n: float
    faults: Faults


class Galil1816:
    """One controller. ``rail`` defaults to a stand-in :class:`Sled` the device steps itself."""

    def __init__(
        self, clock: Clock, config: EmulatorConfig | None = None, rail: RailAxis | None = None
    ) -> None:
        self.clock = clock
        self.config = config or EmulatorConfig()
        self.own_physics = rail is None
        self.sled: Sled | None = None
        if rail is None:
            self.sled = Sled(self.config.sled, self.config.geometry, self.config.start_m)
            rail = self.sled
        self.rail: RailAxis = rail
        self.faults = replace(self.config.faults) if self.config.faults else Faults()
        self.identity = Identity(self.config.revision, self.config.serial)
        self._burned: dict[str, float] = {**FACTORY, **self.config.burned}
        self._burned_globals = Globals()
        self.samples = 0
        self.skipped_samples = 0
        self._next_t = clock.now()
        self._disconnect_hooks: list[Callable[[], None]] = []
        self._power_up()

    # ------------------------------------------------------------------ power, reset, burn
    def _power_up(self, factory: bool = False) -> None:
        if factory:
            self._burned = dict(FACTORY)
            self._burned_globals = Globals()
        g = replace(self._burned_globals, variables={}, tc=0, cw=list(self._burned_globals.cw))
        self.axis = Axis(self.rail, self.config.geometry, self.config.servo, dict(self._burned),
                         faults=self._axis_faults(), dt=g.tm / 1e6)
        self.interpreter = Interpreter(self.axis, g, self.identity, samples=lambda: self.samples,
                                       reset=self._power_up, burn=self._burn)

    def _burn(self) -> None:
        self._burned = dict(self.axis.settings)
        self._burned["PT"] = 0.0
        g = self.interpreter.g
        self._burned_globals = replace(g, variables={}, tc=0, cw=list(g.cw))

    def _axis_faults(self) -> AxisFaults:
        f = self.faults
        return AxisFaults(f.amplifier, f.encoder_stuck, f.forward_limit, f.reverse_limit)

    # ------------------------------------------------------------------ time
    def sample(self) -> None:
        """One servo sample (the plant calls this when it owns the physics). The axis sees the
        faults as they are at the sample (a new snapshot only when one has changed)."""
        f, seen = self.faults, self.axis.faults
        if (seen.amplifier != f.amplifier or seen.encoder_stuck != f.encoder_stuck
                or seen.forward_limit != f.forward_limit or seen.reverse_limit != f.reverse_limit):
            self.axis.faults = self._axis_faults()
        self.axis.sample()
        if self.sled is not None:
            self.sled.step(self.axis.dt)
        self.samples += 1

    def advance(self) -> None:
        """Catch up with the clock (own physics only)."""
        if not self.own_physics:
            return
        now = self.clock.now()
        while self._next_t <= now:
            self.sample()
            self._next_t += self.axis.dt

    async def run(self) -> None:
        """Run the servo until cancelled.

        Own physics: catch up every ``background_period_s`` (and before each command).
        External physics (the plant): one sample per TM at its time on the clock, because the
        plant answers every reading at "now" -- so samples must happen at their own times. A
        loop that falls more than ``MAX_BEHIND`` samples behind (real time under load) skips
        ahead and counts the samples it lost in :attr:`skipped_samples`. On simulated time
        the samples run as loop callbacks (:func:`wamcell.clock.every`: the same timers at the
        same times and the samples in the same turns, so the same run).
        """
        if self.own_physics:
            while True:
                self.advance()
                await asyncio.sleep(self.config.background_period_s)
        self._next_t = self.clock.now()
        await every(self.clock, self._sample_step, self._next_t)

    def follow(self, t: float) -> None:
        """External physics stepped by an owner (the real-time cell's pacer) instead of
        :meth:`run`: the first sample :meth:`sample_until` takes is at ``t``, s on the clock."""
        self._next_t = t

    @property
    def next_sample_at(self) -> float:
        """When the next servo sample is due, s on the clock (:meth:`follow`)."""
        return self._next_t

    def sample_until(self, t: float) -> int:
        """The servo samples due by ``t`` (the plant's own time on the clock, s, which an owner
        stepping the plant may let fall behind the clock), each on the plant as it is at that
        time, as :meth:`run` takes them on simulated time: the owner steps the plant between
        them and nothing steps it within one (the position read and the force set at the same
        instant), so the servo's period is TM of plant time whatever the wall clock does.
        Returns how many."""
        n = 0
        while self._next_t <= t + SAMPLE_TOLERANCE_S:
            self.sample()
            self._next_t += self.axis.dt
            n += 1
        return n

    def _sample_step(self) -> float:
        """One step of :meth:`run` (:func:`wamcell.clock.every`; external physics): the sample
        at its time, and the time of the next one (skipping ahead past ``MAX_BEHIND``)."""
        self.sample()
        dt = self.axis.dt
        next_t = self._next_t = self._next_t + dt
        behind = (self.clock.now() - next_t) / dt
        if behind > MAX_BEHIND:
            self.skipped_samples += int(behind)
            next_t = self._next_t = self.clock.now() + dt
        return next_t

    # ------------------------------------------------------------------ commands
    async def execute(self, text: str) -> Reply | None:
        """Run one command's text; returns its reply (None when muted)."""
        return await self.finish(self.run_command(text))

    def run_command(self, text: str) -> Reply | Wait:
        """The first half of :meth:`execute`, synchronous: catch up, then run the command.
        Returns its reply, or the :class:`Wait` that holds its ``:`` (give it to :meth:`finish`)."""
        self.advance()
        return self.interpreter.run_text(text)

    async def finish(self, result: Reply | Wait) -> Reply | None:
        """The second half of :meth:`execute`: hold a Wait's ``:``, the reply delay, the mute."""
        reply = await self._wait(result) if isinstance(result, Wait) else result
        delay = self.reply_delay_s()
        if delay > 0:
            await asyncio.sleep(delay)
        return None if self.faults.mute else reply

    def reply_delay_s(self) -> float:
        """What :meth:`finish` waits before a reply, s (``reply_latency_s`` + ``slow_reply_s``)."""
        return self.config.reply_latency_s + self.faults.slow_reply_s

    async def download(self, item: Download) -> Reply | None:
        """Answer the end of a ``DL`` (see :meth:`Interpreter.download`)."""
        self.advance()
        reply = self.interpreter.download(item)
        delay = self.reply_delay_s()
        if delay > 0:
            await asyncio.sleep(delay)
        return None if self.faults.mute else reply

    def refuse(self, tc: int = ErrorCode.BUFFER_FULL) -> Reply | None:
        reply = self.interpreter.refuse(tc)
        return None if self.faults.mute else reply

    async def _wait(self, wait: Wait) -> Reply:
        start = self.clock.now()
        gone = CLIENT_GONE.get()
        if wait.kind == "ms":
            end = start + wait.ms / 1000
            while gone is not None and end - self.clock.now() > GONE_POLL_S:
                await self.clock.sleep_until(self.clock.now() + GONE_POLL_S)
                if gone():
                    raise LinkClosed("galil1816: the client left during WT")
            await self.clock.sleep_until(end)
            self.advance()
            return OK
        poll = max(self.axis.dt, 0.001)
        done = self.axis.in_position if wait.kind == "in_position" else (lambda: not self.axis.moving)
        next_look = start + GONE_POLL_S
        while True:
            self.advance()
            if done():
                return OK
            if gone is not None and self.clock.now() >= next_look:
                next_look = self.clock.now() + GONE_POLL_S
                if gone():
                    raise LinkClosed(f"galil1816: the client left during a {wait.kind} wait")
            if wait.kind == "in_position" and wait.ms >= 0 and self.clock.now() - start >= wait.ms / 1000:
                self.axis.sc = StopCode.MC_TIMEOUT  # TW expired (ref §3.3 MC)
                return OK
            await asyncio.sleep(poll)

    # ------------------------------------------------------------------ control API
    def state(self) -> RailState:
        self.advance()
        ax = self.axis
        force = ax.volts * self.config.servo.force_per_volt if self.sled is None else self.sled.motor_force
        return RailState(
            time_s=self.clock.now(), samples=self.samples, tp=ax.tp, rp=ax.rp, te=ax.te, rv=ax.rv,
            sc=ax.sc, moving=ax.moving, motor_on=ax.motor_on, pt=ax.pt,
            motion=ax.motion.kind if ax.motion is not None else "idle", volts=ax.volts,
            x_m=self.rail.position(), v_mps=self.rail.velocity(),
            force_n=force,
            faults=replace(self.faults),
        )

    def set_fault(self, name: str, value: Any = True) -> None:
        names = {f.name: f.type for f in fields(Faults)}
        if name not in names:
            raise ConfigError(f"unknown fault {name!r} (expected one of {', '.join(names)})", key=name,
                              value=value, expected=", ".join(names))
        self.advance()
        if name == "slow_reply_s":
            try:
                seconds = float(value)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"slow_reply_s = {value!r} (expected seconds >= 0)", key=name, value=value,
                                  expected="seconds >= 0") from exc
            if not seconds >= 0:
                raise ConfigError(f"slow_reply_s = {value!r} (expected seconds >= 0)", key=name, value=value,
                                  expected="seconds >= 0")
            self.faults.slow_reply_s = seconds
        else:
            setattr(self.faults, name, bool(value))

    def on_disconnect(self, hook: Callable[[], None]) -> Callable[[], None]:
        """Register a transport's "close all" hook; returns a function that unregisters it."""
        self._disconnect_hooks.append(hook)
        return lambda: self._disconnect_hooks.remove(hook) if hook in self._disconnect_hooks else None

    def disconnect_all(self) -> None:
        for hook in list(self._disconnect_hooks):
            hook()

    def push(self, newtons: float) -> None:
        self._stand_in().external_force = _finite("push", newtons, "newtons")

    def place(self, x_m: float) -> None:
        x = _finite("place", x_m, "metres")
        geo = self.config.geometry
        if not geo.reverse_stop_m <= x <= geo.forward_stop_m:
            raise ConfigError(f"place {x_m!r}: the track's hard stops are at {geo.reverse_stop_m:g} and "
                              f"{geo.forward_stop_m:g} m", key="place", value=x_m,
                              expected="metres on the track")
        self.advance()
        self._stand_in().place(x)

    def _stand_in(self) -> Sled:
        if self.sled is None:
            raise ConfigError("the plant owns the sled; push it there", key="rail", expected="own physics")
        return self.sled


def _finite(what: str, value: float, unit: str) -> float:
    """A finite float from a control input, else ConfigError (nothing is changed)."""
    number = float(value)
    if not math.isfinite(number):
        raise ConfigError(f"{what} {value!r}: expected a finite number of {unit}", key=what, value=value,
                          expected=f"finite {unit}")
    return number
