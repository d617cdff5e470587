"""An in-memory ring on the running event loop: deterministic, no threads (simulated time).

One :class:`MemoryRing` stands for the whole replicated memory; each node gets a
:class:`MemoryBackend` from :meth:`MemoryRing.backend`. Deliveries are loop callbacks
(``call_soon``, or ``call_later(latency_s)``) in ascending node order, so on a
:class:`wamcell.clock.SimEventLoop` every run is the same, bit for bit.

Faults (STYLE 7), for tests and scenarios: :meth:`MemoryRing.kill` makes a node vanish —
announced (a process dying: its socket closes, liveliness drops at once) or silent (a cable
cut: peers only see its records stop) — and :meth:`MemoryRing.inject` delivers arbitrary bytes
to a node as if a peer had published them.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass

from shm_ring.backend import RingSink
from shm_ring.config import MemoryConfig
from wamcell.errors import LinkClosed, LinkError

#: A delivery: called with the receiving node's sink.
_Action = Callable[[RingSink], None]


@dataclass
class _Member:
    sink: RingSink
    loop: asyncio.AbstractEventLoop
    alive: bool = True


class MemoryRing:
    """The shared medium of in-memory nodes; ``latency_s`` delays every delivery (loop time)."""

    def __init__(self, latency_s: float = 0.0) -> None:
        if not 0 <= latency_s <= 1.0:
            raise ValueError(f"latency_s must be within 0..1 s, got {latency_s}")
        self.latency_s = latency_s
        self._members: dict[int, _Member] = {}

    @classmethod
    def from_config(cls, config: MemoryConfig) -> MemoryRing:
        """The ring of ``[ring.memory]`` (the runner makes one per process, shared by all nodes)."""
        return cls(config.latency_s)

    def backend(self, node_id: int) -> MemoryBackend:
        """A backend for one node of this ring (``node_id`` must match ``RingNode``'s)."""
        return MemoryBackend(self, node_id)

    @property
    def members(self) -> tuple[int, ...]:
        """Ids of the nodes currently joined, ascending."""
        return tuple(sorted(n for n, m in self._members.items() if m.alive))

    def kill(self, node_id: int, *, announce: bool) -> None:
        """Make ``node_id`` vanish: it neither sends nor receives any more.

        ``announce=True`` tells the others its liveliness dropped (after ``latency_s``), as a
        killed process's closed socket does; ``False`` is silent, as a cut cable is.
        """
        member = self._members.get(node_id)
        if member is None or not member.alive:
            raise LinkError(f"memory ring: node {node_id} is not joined")
        member.alive = False
        del self._members[node_id]
        if announce:
            self._broadcast(node_id, lambda sink: sink.on_liveliness(node_id, False))

    def inject(self, to_node: int, from_node: int, data: bytes) -> None:
        """Deliver ``data`` to ``to_node`` as if ``from_node`` had published it."""
        member = self._members.get(to_node)
        if member is None:
            raise LinkError(f"memory ring: node {to_node} is not joined")
        self._deliver(member, lambda sink: sink.on_record(from_node, bytes(data), False))

    def _join(self, node_id: int, sink: RingSink) -> None:
        if node_id in self._members:
            raise LinkError(f"memory ring: node {node_id} already joined")
        loop = asyncio.get_running_loop()
        self._broadcast(node_id, lambda s: s.on_liveliness(node_id, True))
        self._members[node_id] = _Member(sink, loop)
        # Like a liveliness subscriber with history: the newcomer learns who is there.
        for other in self.members:
            if other != node_id:
                self._deliver(self._members[node_id], _alive(other))

    def _leave(self, node_id: int) -> None:
        if self._members.pop(node_id, None) is not None:
            self._broadcast(node_id, lambda sink: sink.on_liveliness(node_id, False))

    def _publish(self, node_id: int, data: bytes) -> None:
        self._broadcast(node_id, lambda sink: sink.on_record(node_id, data, False))

    def _broadcast(self, sender: int, action: _Action) -> None:
        for other in self.members:
            if other != sender:
                self._deliver(self._members[other], action)

    def _deliver(self, member: _Member, action: _Action) -> None:
        def run() -> None:
            if member.alive:
                action(member.sink)

        if self.latency_s > 0:
            member.loop.call_later(self.latency_s, run)
        else:
            member.loop.call_soon(run)


class MemoryBackend:
    """One node's port onto a :class:`MemoryRing`."""

    has_liveliness = True

    def __init__(self, ring: MemoryRing, node_id: int) -> None:
        self._ring = ring
        self._node_id = node_id
        self._open = False
        self._closed = False

    async def open(self, node_id: int, sink: RingSink) -> None:
        if node_id != self._node_id:
            raise LinkError(f"memory ring: backend made for node {self._node_id}, opened as {node_id}")
        if self._open or self._closed:
            raise LinkError(f"memory ring: node {node_id} backend already used")
        self._ring._join(node_id, sink)
        self._open = True

    def publish(self, data: bytes) -> None:
        if not self._open:
            raise LinkClosed(f"memory ring: node {self._node_id} is not open")
        member = self._ring._members.get(self._node_id)
        if member is None:  # killed by a fault injection: the node's "process" is gone
            return
        self._ring._publish(self._node_id, bytes(data))

    async def close(self) -> None:
        if self._open:
            self._ring._leave(self._node_id)
        self._open = False
        self._closed = True


def _alive(node_id: int) -> _Action:
    return lambda sink: sink.on_liveliness(node_id, True)
