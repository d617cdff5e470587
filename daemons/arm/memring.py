"""An in-memory ring for one-process runs on simulated time: every node sees every other
node's latest record at once; ages come from the shared clock. Deterministic (no threads)."""

from __future__ import annotations

from daemons.arm.ports import PeerRecord, PeerView
from wamcell.clock import Clock


class MemoryRing:
    """The shared memory: one slot per side."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.slots: dict[str, tuple[float, PeerRecord]] = {}
        self.cut: set[str] = set()  #: sides whose writes are lost (a dead peer, for tests)

    def node(self, side: str, peer: str) -> MemoryRingNode:
        return MemoryRingNode(self, side, peer)


class MemoryRingNode:
    """One node: writes its own slot, reads its peer's."""

    def __init__(self, ring: MemoryRing, side: str, peer: str) -> None:
        self.ring, self.side, self.peer_side = ring, side, peer

    async def publish(self, record: PeerRecord) -> None:
        if self.side not in self.ring.cut:
            self.ring.slots[self.side] = (self.ring.clock.now(), record)

    def peer(self) -> PeerView | None:
        slot = self.ring.slots.get(self.peer_side)
        if slot is None:
            return None
        written, record = slot
        return PeerView(record, self.ring.clock.now() - written)

    async def aclose(self) -> None:
        return None
