"""The measured periodic loop (STYLE 13): pacing on a Clock, and libbarrett-like statistics.

``PeriodicLoop(clock, period_s).ticks()`` yields one :class:`Tick` per control cycle, released
on the grid ``t0 + k·T``. On a :class:`~wamcell.clock.RealClock` the wait is an asyncio sleep to
just before the release point and a short spin (ARCHITECTURE "Timing"); on a
:class:`~wamcell.clock.SimClock` it is exact. The time from a tick's wake-up to the request for
the next tick is that cycle's compute time (I/O waits included).

**A late cycle** (the defined answer, ARCHITECTURE "every kind of sleep has rare stalls"): a cycle
runs only inside its own slot ``[t0 + k·T, t0 + (k+1)·T)``.

* It may start late inside its slot (the wake-up lateness is measured).
* If its compute ends after the next release point, it is an **overrun**; that release point
  and any others already passed are **missed**: the loop skips to the next release point in
  the future and counts each skipped one. Nothing is run twice to "catch up".
* If the loop wakes up after its slot has ended (a stall in the sleep), the same: the release
  points passed are missed and the loop waits for the next one.

So the tick index ``k`` always equals the release point's number, and a controller that needs
"time since trigger" reads it from the release time, never from a cycle count.
"""

from __future__ import annotations

import array
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from wamcell.clock import Clock
from wamcell.errors import ConfigError

#: allowed control periods, s: 1 kHz ... 100 Hz (500 Hz is the thesis's rate)
MIN_PERIOD_S = 0.001
MAX_PERIOD_S = 0.01


@dataclass(frozen=True)
class Tick:
    """One control cycle: release point number ``k``, its release time and the wake-up time, s."""

    k: int
    release: float
    wake: float

    @property
    def lateness(self) -> float:
        return self.wake - self.release


class Running:
    """Running min / mean / max / standard deviation (Welford), in the units fed."""

    __slots__ = ("_m2", "max", "mean", "min", "n")

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self._m2 = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, x: float) -> None:
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self._m2 += d * (x - self.mean)
        self.min = min(self.min, x)
        self.max = max(self.max, x)

    @property
    def stdev(self) -> float:
        return math.sqrt(self._m2 / (self.n - 1)) if self.n > 1 else 0.0

    def summary(self) -> Summary:
        if self.n == 0:
            return Summary(0, 0.0, 0.0, 0.0, 0.0)
        return Summary(self.n, self.min, self.mean, self.max, self.stdev)


class Samples:
    """The last ``size`` samples (preallocated: adding allocates nothing) and their
    percentiles, for figures a running mean hides (p50, p99).

    The samples are kept in an ``array.array`` of doubles: storing a float there is a C
    assignment, where a numpy item assignment converts through a numpy scalar (~10 samples
    per arm and cycle); the percentiles read the same doubles through a numpy view."""

    __slots__ = ("_a", "_size", "n")

    def __init__(self, size: int = 100_000) -> None:
        self._a = array.array("d", bytes(8 * size))
        self._size = size
        self.n = 0

    def add(self, x: float) -> None:
        n = self.n
        self._a[n % self._size] = x
        self.n = n + 1

    def values(self) -> npt.NDArray[np.float64]:
        """The samples kept, s (oldest first until the window wraps, then in ring order)."""
        return np.frombuffer(self._a, dtype=np.float64)[:min(self.n, self._size)]

    def percentiles_us(self, prefix: str) -> dict[str, float]:
        """``{prefix_p50_us, prefix_p99_us, prefix_max_us}`` of the samples kept (s → µs)."""
        a = self.values()
        if not a.size:
            return {}
        p50, p99 = np.percentile(a, (50, 99))
        return {f"{prefix}_p50_us": float(p50) * 1e6, f"{prefix}_p99_us": float(p99) * 1e6,
                f"{prefix}_max_us": float(a.max()) * 1e6}


@dataclass(frozen=True)
class Summary:
    n: int
    min: float
    mean: float
    max: float
    stdev: float

    def us(self) -> str:
        """``min/mean/max/sd`` in microseconds, for a log line."""
        return f"{self.min * 1e6:.0f}/{self.mean * 1e6:.0f}/{self.max * 1e6:.0f}/{self.stdev * 1e6:.0f}"


@dataclass(frozen=True)
class LoopStats:
    """A snapshot of the loop's statistics (times in s)."""

    period_s: float      #: the nominal period
    cycles: int          #: cycles run
    missed: int          #: release points skipped (no cycle ran in their slot)
    overruns: int        #: cycles whose compute ended after the next release point
    period: Summary      #: wake-to-wake interval of consecutive cycles
    compute: Summary     #: wake to end of the cycle's work
    lateness: Summary    #: wake-up minus release point

    def line(self) -> str:
        """One line for people and journald."""
        return (f"loop {1 / self.period_s:.0f} Hz: cycles={self.cycles} missed={self.missed} "
                f"overruns={self.overruns} period_us(min/mean/max/sd)={self.period.us()} "
                f"compute_us={self.compute.us()} late_us={self.lateness.us()}")

    def as_dict(self) -> dict[str, float | int]:
        out: dict[str, float | int] = {
            "rate_hz": 1 / self.period_s, "cycles": self.cycles, "missed": self.missed,
            "overruns": self.overruns,
        }
        for name in ("period", "compute", "lateness"):
            s: Summary = getattr(self, name)
            for f in ("min", "mean", "max", "stdev"):
                out[f"{name}_{f}_us"] = getattr(s, f) * 1e6
        return out


class PeriodicLoop:
    """Paces cycles at ``period_s`` on ``clock`` and measures them (see the module doc)."""

    def __init__(self, clock: Clock, period_s: float) -> None:
        if not (isinstance(period_s, int | float) and MIN_PERIOD_S <= period_s <= MAX_PERIOD_S):
            raise ConfigError(
                f"control period {period_s!r} s out of range",
                key="period_s", value=period_s,
                expected=f"{MIN_PERIOD_S} <= period_s <= {MAX_PERIOD_S} s (1 kHz ... 100 Hz)",
            )
        self.clock = clock
        self.period_s = float(period_s)
        self.cycles = 0
        self.missed = 0
        self.overruns = 0
        self.last_compute = 0.0  #: compute time of the last finished cycle, s
        self._period = Running()
        self._compute = Running()
        self._late = Running()
        self.period_samples = Samples()
        self.late_samples = Samples()

    def stats(self) -> LoopStats:
        return LoopStats(self.period_s, self.cycles, self.missed, self.overruns,
                         self._period.summary(), self._compute.summary(), self._late.summary())

    def percentiles(self) -> dict[str, float]:
        """Period and lateness p50/p99/max, µs (``period_p99_us``, ``lateness_p99_us``, ...)."""
        return {**self.period_samples.percentiles_us("period"),
                **self.late_samples.percentiles_us("lateness")}

    def _next_after(self, t0: float, t: float) -> int:
        """Number of the first release point strictly after time ``t``."""
        return math.floor((t - t0) / self.period_s) + 1

    async def ticks(self, start: float | None = None) -> AsyncIterator[Tick]:
        """Yield cycles forever (break out of the ``async for`` to stop); release point 0 is
        ``start`` (default: now)."""
        clock, T = self.clock, self.period_s
        t0 = clock.now() if start is None else start
        k = 0
        last_wake: float | None = None
        while True:
            await clock.sleep_until(t0 + k * T)
            wake = clock.now()
            if wake >= t0 + (k + 1) * T:  # woke after the slot ended: a stall
                k_next = self._next_after(t0, wake)
                self.missed += k_next - k
                k = k_next
                continue
            if last_wake is not None:
                self._period.add(wake - last_wake)
                self.period_samples.add(wake - last_wake)
            last_wake = wake
            self._late.add(wake - (t0 + k * T))
            self.late_samples.add(wake - (t0 + k * T))
            yield Tick(k, t0 + k * T, wake)
            end = clock.now()
            self.cycles += 1
            self.last_compute = end - wake
            self._compute.add(end - wake)
            k_next = k + 1
            if end > t0 + (k + 1) * T:  # ran past the next release point: skip it
                k_next = max(self._next_after(t0, end), k + 2)
            if k_next > k + 1:
                self.overruns += 1
                self.missed += k_next - (k + 1)
            k = k_next
