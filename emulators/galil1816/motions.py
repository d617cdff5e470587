"""The motion modes of the axis, each a small object stepped once per servo sample.

Every mode gets the sample's inputs (:class:`SampleIO`) and the reference (RP, its speed)
and returns a :class:`Step`: the new reference, and a stop code once it has finished. Homing
(HM, FE, FI) may also ask the axis to define the position (``define_zero_at``: the TP value
that becomes 0). Settings (SP, AC, DC, HV, JG ...) are read live every sample, so changing
them during motion acts at once (ref §8 Q4: chosen so because PT mode needs exactly that).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from emulators.galil1816.profiler import approach, jog
from wamcell.protocols.galil import StopCode


@dataclass(frozen=True, slots=True)
class SampleIO:
    """Inputs of one sample: ``home`` is ``_HM`` (after CN polarity); ``index_at`` the TP
    value at which an encoder index pulse was crossed during this sample, if one was."""

    tp: int
    home: bool
    index_at: float | None
    settings: Mapping[str, float]
    dt: float


@dataclass(frozen=True, slots=True)
class Step:
    rp: float
    rv: float
    done: int | None = None  # stop code when the motion has finished
    define_zero_at: float | None = None


class Move:
    """PA/PR (and PT tracking, whose target changes on the fly): trapezoid at SP/AC/DC."""

    kind = "move"

    def __init__(self, target: float, *, speed_key: str = "SP", done_code: int = StopCode.AT_TARGET) -> None:
        self.target = target
        self.speed_key = speed_key
        self.done_code = done_code

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        return Step(*self.advance(rp, rv, io.settings, io.dt))

    def advance(self, rp: float, rv: float, s: Mapping[str, float], dt: float
                ) -> tuple[float, float, int | None]:
        """:meth:`step` without its objects: (rp, rv, done). A move reads only the settings and
        dt of the sample, so the axis' servo loop calls this directly (PT tracking is a Move
        every sample), without building a :class:`SampleIO` and a :class:`Step`."""
        p, v, arrived = approach(rp, rv, self.target, vmax=s[self.speed_key], acc=s["AC"], dec=s["DC"], dt=dt)
        return p, v, self.done_code if arrived else None


class Jog:
    """JG: run at the (live) jog speed until stopped."""

    kind = "jog"

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        s = io.settings
        p, v = jog(rp, rv, s["JG"], acc=s["AC"], dec=s["DC"], dt=io.dt)
        return Step(p, v)


class Stop:
    """A decelerated stop at DC (ST) or SD (limits), ending with ``code``."""

    kind = "stop"

    def __init__(self, code: int, dec_key: str = "DC") -> None:
        self.code = code
        self.dec_key = dec_key

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        dec = io.settings[self.dec_key]
        p, v = jog(rp, rv, 0.0, acc=dec, dec=dec, dt=io.dt)
        return Step(p, v, self.code if v == 0.0 else None)


class Home:
    """HM, three stages (ref §4.1):

    1. at SP toward the home input's change (backward if ``_HM`` is 1, forward if 0); when it
       changes, decelerate at DC to a stop;
    2. back at HV until it changes again; stop instantly;
    3. forward at HV to the next index pulse; return to it and define it as 0 -> SC 10.
    """

    kind = "home"

    def __init__(self, home_now: bool) -> None:
        self.start_state = home_now
        self.direction = -1.0 if home_now else 1.0
        self.stage = 1
        self.braking = False
        self.final: Move | None = None

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        s, dt = io.settings, io.dt
        if self.final is not None:
            st = self.final.step(io, rp, rv)
            return Step(st.rp, st.rv, StopCode.HOMED if st.done is not None else None)
        if self.stage == 1:
            if not self.braking and io.home != self.start_state:
                self.braking = True
            if self.braking:
                p, v = jog(rp, rv, 0.0, acc=s["DC"], dec=s["DC"], dt=dt)
                if v == 0.0:
                    self.stage = 2
                return Step(p, v)
            p, v = jog(rp, rv, self.direction * s["SP"], acc=s["AC"], dec=s["DC"], dt=dt)
            return Step(p, v)
        if self.stage == 2:
            if io.home == self.start_state:  # crossed back over the transition
                self.stage = 3
                return Step(rp, 0.0)  # "stopped instantaneously"
            p, v = jog(rp, rv, -self.direction * s["HV"], acc=s["AC"], dec=s["DC"], dt=dt)
            return Step(p, v)
        if io.index_at is not None:
            # latched: redefine so the index is 0, then go back to it at HV (a few counts)
            self.final = Move(0.0, speed_key="HV", done_code=StopCode.HOMED)
            return Step(rp - io.index_at, 0.0, define_zero_at=io.index_at)
        p, v = jog(rp, rv, s["HV"], acc=s["AC"], dec=s["DC"], dt=dt)
        return Step(p, v)


class FindEdge:
    """FE: at SP toward the home input's change (same direction rule as HM); decelerate at
    DC when it changes; no position redefinition; SC 9 (ref §4.3)."""

    kind = "find_edge"

    def __init__(self, home_now: bool) -> None:
        self.start_state = home_now
        self.direction = -1.0 if home_now else 1.0
        self.braking = False

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        s = io.settings
        if not self.braking and io.home != self.start_state:
            self.braking = True
        target = 0.0 if self.braking else self.direction * s["SP"]
        p, v = jog(rp, rv, target, acc=s["AC"], dec=s["DC"], dt=io.dt)
        return Step(p, v, StopCode.FOUND_EDGE if self.braking and v == 0.0 else None)


class FindIndex:
    """FI: jog at JG until an index pulse, latch it and decelerate; back to it at HV and
    define it as 0; SC 10 (ref §4.3)."""

    kind = "find_index"

    def __init__(self, jog_speed: float) -> None:
        self.direction = math.copysign(1.0, jog_speed)
        self.latched = False
        self.final: Move | None = None

    def step(self, io: SampleIO, rp: float, rv: float) -> Step:
        s = io.settings
        if self.final is not None:
            st = self.final.step(io, rp, rv)
            return Step(st.rp, st.rv, StopCode.HOMED if st.done is not None else None)
        if self.latched:
            p, v = jog(rp, rv, 0.0, acc=s["DC"], dec=s["DC"], dt=io.dt)
            if v == 0.0:
                self.final = Move(0.0, speed_key="HV")
            return Step(p, v)
        if io.index_at is not None:
            self.latched = True
            return Step(rp - io.index_at, rv, define_zero_at=io.index_at)
        p, v = jog(rp, rv, s["JG"], acc=s["AC"], dec=s["DC"], dt=io.dt)
        return Step(p, v)


Motion = Move | Jog | Stop | Home | FindEdge | FindIndex
