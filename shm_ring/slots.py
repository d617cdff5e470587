"""What a ring node knows of each peer slot: views handed out, counters, and inner state."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from shm_ring.record import RingRecord
from shm_ring.trigger import CycleOffset
from wamcell.errors import ProtocolError


@dataclass(frozen=True)
class SlotView:
    """A peer's slot as this node sees it now.

    ``age_s``: time since the newest record arrived (this node's clock), ``None`` if none yet.
    ``alive``: the transport's liveliness (``None`` before it said anything).
    ``error``: set when the newest arrival on this slot was malformed or incompatible.
    """

    node_id: int
    record: RingRecord | None
    received_at: float | None
    age_s: float | None
    stale: bool
    alive: bool | None
    error: ProtocolError | None

    @property
    def lost(self) -> bool:
        """Stale or announced gone: cooperative motion must not rely on this peer."""
        return self.stale or self.alive is False


@dataclass(frozen=True)
class PeerLoss:
    """A peer that was fresh became lost at ``at`` (this node's clock), and why."""

    node_id: int
    at: float
    reason: str


@dataclass
class RingStats:
    """Counters since the node opened."""

    published: int = 0
    heartbeats: int = 0
    received: int = 0
    received_shm: int = 0
    malformed: int = 0
    duplicates: int = 0
    missed: int = 0
    restarts: int = 0
    foreign: int = 0
    late_triggers: int = 0


@dataclass
class Slot:
    """A peer slot's mutable state inside ``RingNode`` (not for outside use)."""

    node_id: int
    offset: CycleOffset
    record: RingRecord | None = None
    received_at: float | None = None
    alive: bool | None = None
    error: ProtocolError | None = None
    was_fresh: bool = False
    pending: deque[tuple[int, float]] = field(default_factory=lambda: deque(maxlen=256))
