"""Bus timing: a 1 Mbit/s wire shared by every frame, with worst-case bit stuffing.

Each frame occupies the wire for ``frame_bits(frame, stuffing=True) / bit_rate`` seconds
(47 + 8·DLC bits incl. interframe space, plus up to one stuff bit per 4 of the 34 + 8·DLC
stuffable bits: 65 µs for a GET, 85 µs for a 3-byte position reply, 135 µs for packed torques). A reply is
ready ``reply_latency_s`` after the request has been received (the WAM manual's 75 µs);
replies ready together go out in arbitration order (lowest id first), one after another.

A *control cycle* starts at each GET P to group 4; the model reports, per cycle, how long
the wire was busy and that as a share of the cycle period (reference §5.6: about 0.8 ms of
2 ms for a 7-DOF arm before stuffing; 0.93 ms here with worst-case stuffing). Frames are
counted in the cycle in which they are sent or scheduled, so a host that issues cycles
faster than the wire can carry them (e.g. catching up after a stall) shows a utilisation
above 1: the demand exceeded the bus.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from wamcell.links.memory import frame_bits
from wamcell.protocols.frame import CanFrame


@dataclass
class CycleStats:
    cycles: int = 0
    last_period_s: float = 0.0
    last_busy_s: float = 0.0
    last_utilisation: float = 0.0
    max_utilisation: float = 0.0
    sum_utilisation: float = 0.0
    history: list[float] = field(default_factory=list)

    @property
    def mean_utilisation(self) -> float:
        return self.sum_utilisation / self.cycles if self.cycles else 0.0


def _wire_order(ready_frame: tuple[float, CanFrame]) -> tuple[float, int]:
    """Arbitration among frames ready together: ready time, then lowest id."""
    return ready_frame[0], ready_frame[1].can_id


class WireModel:
    def __init__(self, bit_rate: float = 1e6, *, stuffing: bool = True, latency: float = 75e-6,
                 history: int = 1000) -> None:
        self.bit_rate = bit_rate
        self.stuffing = stuffing
        self.latency = latency
        self.free_at = -math.inf
        self.busy_total = 0.0
        self.stats = CycleStats()
        self._cycle_start: float | None = None
        self._cycle_busy = 0.0
        self._history = history
        #: wire time per DLC 0..8, s: ``duration`` of a frame of that length, reckoned once
        #: (``bit_rate`` and ``stuffing`` are fixed from here on)
        self._durations = tuple(frame_bits(CanFrame(0, bytes(n)), stuffing=stuffing) / bit_rate
                                for n in range(9))

    def duration(self, frame: CanFrame) -> float:
        """The time ``frame`` holds the wire, s."""
        return self._durations[len(frame.data)]

    def _busy(self, d: float) -> None:
        self.busy_total += d
        self._cycle_busy += d

    def observe(self, frame: CanFrame, t_end: float) -> None:
        """A frame someone else sent finished at ``t_end`` (it held the wire before that)."""
        self._busy(self.duration(frame))
        self.free_at = max(self.free_at, t_end)

    def schedule(self, frames: Iterable[tuple[float, CanFrame]]) -> list[tuple[float, CanFrame]]:
        """(ready time, frame) → (time the frame has been transmitted, frame), in wire order."""
        out = []
        durations, free_at = self._durations, self.free_at
        for ready, frame in sorted(frames, key=_wire_order):
            d = durations[len(frame.data)]
            free_at = (free_at if free_at > ready else ready) + d  # max(ready, free_at) + d
            self.busy_total += d
            self._cycle_busy += d
            out.append((free_at, frame))
        self.free_at = free_at
        return out

    def cycle_start(self, t: float) -> None:
        """A new control cycle begins at ``t`` (the GET P to group 4 was received)."""
        if self._cycle_start is not None and t > self._cycle_start:
            s = self.stats
            s.cycles += 1
            s.last_period_s = t - self._cycle_start
            s.last_busy_s = self._cycle_busy
            s.last_utilisation = self._cycle_busy / s.last_period_s
            s.max_utilisation = max(s.max_utilisation, s.last_utilisation)
            s.sum_utilisation += s.last_utilisation
            s.history.append(s.last_utilisation)
            del s.history[:-self._history]
        self._cycle_start = t
        # the GET P itself belongs to the new cycle
        self._cycle_busy = 0.0
