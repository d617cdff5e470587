"""The shared trigger of thesis A.3 ("Triggered Ramp", Figure A.6), as pure functions.

In the thesis, reflective memory delivered one trigger signal to both WAM targets "within the
same integration time step"; each target then ran a ramp (bias 1, slope 1 per step, clamped
at the trajectory length) that indexed the secondary, cooperative trajectory.

Over a network a message cannot arrive "in the same step", so the trigger carries the *cycle
at which it takes effect*, chosen ahead by the writer (``arm(..., at_cycle=now + lead)``):

* Each record carries the trigger its writer holds: ``(trigger_id, origin, cycle)``, with
  ``cycle`` in the *writer's* cycle numbering. It is state, not an event: every record
  repeats it, so one lost message loses nothing.
* A node that sees a newer trigger (higher ``(trigger_id, origin)``) adopts it, converting
  the cycle into its own numbering with the measured cycle offset to that writer
  (:class:`CycleOffset`, made symmetric with the peer's own estimate carried in its records:
  :func:`symmetric_offset`), and from then on repeats it in its own records — which is also the
  acknowledgement the origin can wait for.
* Two free-running loops of the same period differ by a fixed phase; "the same control cycle"
  means the cycle whose start is nearest to the peer's (|Δt| <= period/2 plus the one-way
  latency). On simulated time in lockstep it is exactly the same cycle number and instant.
* The trajectory index is computed from the trigger cycle, not counted from when a node
  noticed it (:func:`trajectory_index`), as the thesis's ramp subtracts the trigger time from
  the current time: a node that learns of a trigger late still indexes the same trajectory
  point as its peer, and :attr:`Trigger.late_cycles` says how late it was.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass

from shm_ring.record import NO_CYCLE, TriggerWire
from wamcell.errors import ProtocolError


@dataclass(frozen=True)
class Trigger:
    """A trigger as one node holds it, in that node's own cycle numbering.

    ``cycle`` is the local cycle at which the node acts, ``None`` when disarmed.
    ``late_cycles`` > 0 means the node adopted it that many cycles after ``cycle``.
    """

    trigger_id: int
    origin: int
    cycle: int | None
    late_cycles: int = 0

    @property
    def key(self) -> tuple[int, int]:
        """Total order of triggers: a higher key wins, on every node alike."""
        return (self.trigger_id, self.origin)

    def wire(self) -> TriggerWire:
        """This trigger as the node's own records carry it."""
        return TriggerWire(self.trigger_id, self.origin, NO_CYCLE if self.cycle is None else self.cycle)


def arm(current: Trigger | None, origin: int, at_cycle: int, now_cycle: int) -> Trigger:
    """A new trigger by node ``origin`` taking effect at its cycle ``at_cycle``.

    Raises :class:`ProtocolError` unless ``at_cycle > now_cycle``: a trigger must be chosen
    ahead, or the peer could never act in the same cycle.
    """
    if at_cycle <= now_cycle:
        raise ProtocolError(f"trigger at cycle {at_cycle} is not ahead of the current cycle {now_cycle}")
    return Trigger(_next_id(current), origin, at_cycle)


def disarm(current: Trigger | None, origin: int) -> Trigger:
    """A newer trigger that cancels whatever was armed (nodes stop waiting for it)."""
    return Trigger(_next_id(current), origin, None)


def adopt(current: Trigger | None, wire: TriggerWire, offset: float, now_cycle: int) -> Trigger | None:
    """The trigger to hold after seeing ``wire`` in a peer's record.

    ``offset`` is how many cycles the peer's numbering is ahead of ours (:class:`CycleOffset`).
    Returns ``current`` unchanged unless ``wire`` is newer. The converted cycle is frozen at
    adoption, so later drift of the offset estimate cannot move an armed trigger.
    """
    if wire.trigger_id == 0:
        return current
    if current is not None and (wire.trigger_id, wire.origin) <= current.key:
        return current
    if wire.cycle == NO_CYCLE:
        return Trigger(wire.trigger_id, wire.origin, None)
    local = to_local(wire.cycle, offset)
    return Trigger(wire.trigger_id, wire.origin, local, max(0, now_cycle - local))


def to_local(peer_cycle: int, offset: float) -> int:
    """The local cycle nearest to the peer's ``peer_cycle`` (half-up, deterministic)."""
    return math.floor(peer_cycle - offset + 0.5)


def symmetric_offset(mine: float | None, theirs: float | None) -> float | None:
    """How many cycles a peer's counter is ahead of ours, with the latency cancelled.

    ``mine`` is our one-way estimate of the peer (:class:`CycleOffset`: true offset minus the
    latency peer->us, in cycles); ``theirs`` is the peer's one-way estimate of us, as its
    records report it (minus offset, minus the latency us->peer). Half their difference is the
    true offset when the two latencies are equal. Without the peer's estimate, ``mine`` alone.
    """
    if mine is None or theirs is None:
        return mine
    return (mine - theirs) / 2


def fired(trigger: Trigger | None, cycle: int) -> bool:
    """Whether ``trigger`` has taken effect at local ``cycle``."""
    return trigger is not None and trigger.cycle is not None and cycle >= trigger.cycle


def trajectory_index(trigger: Trigger | None, cycle: int, n_points: int) -> int | None:
    """0-based index into an ``n_points`` trajectory at local ``cycle``; ``None`` before the trigger.

    The thesis's ramp (A.3) starts at 1 (bias block) and is clamped at the trajectory length:
    its value is this index + 1 (Simulink's Selector counts from 1).
    """
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    if trigger is None or trigger.cycle is None or cycle < trigger.cycle:
        return None
    return min(cycle - trigger.cycle, n_points - 1)


def _next_id(current: Trigger | None) -> int:
    return 1 if current is None else current.trigger_id + 1


class CycleOffset:
    """Estimate of how many cycles a peer's counter is ahead of ours (a real number).

    Each sample is ``peer_cycle - my_cycle_at_reception`` where the local cycle is continuous
    (``last published cycle + elapsed / period``); it underestimates the true offset by the
    one-way latency in cycles. The estimate is the median of the last ``window`` samples, so
    a late delivery or a stalled loop does not move it.
    """

    def __init__(self, window: int = 64) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._samples: deque[float] = deque(maxlen=window)
        self._median: float | None = None
        self._dirty = False

    def add(self, sample: float) -> None:
        """Record one sample, in cycles."""
        self._samples.append(sample)
        self._dirty = True

    def reset(self) -> None:
        """Forget all samples (the peer restarted with a new counter)."""
        self._samples.clear()
        self._median, self._dirty = None, False

    @property
    def value(self) -> float | None:
        """The median sample, or ``None`` before the first one.

        Computed once per change: it is read twice by every publish, on the writer's path.
        """
        if self._dirty:
            self._median, self._dirty = statistics.median(self._samples), False
        return self._median
