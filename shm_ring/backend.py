"""The one small port every ring transport implements (STYLE 3).

A backend moves opaque record bytes between the nodes of one ring and reports which nodes are
alive. It knows nothing of the record layout: :class:`shm_ring.node.RingNode` encodes, decodes
and keeps the slots. Two backends exist: :mod:`shm_ring.memory` (loop-native, deterministic,
for simulated time) and :mod:`shm_ring.zenoh_backend` (zenoh SHM on one host, TCP across).

Threading contract: a backend may call :meth:`RingSink.on_record` on its own receive thread
(zenoh's callback thread), straight away: the sink stores the record there so that it is
readable without waiting for the event loop, and bridges the rest to the loop itself (see
:mod:`shm_ring.node`, "Threading"). :meth:`RingSink.on_liveliness` is called only on the
event-loop thread that called :meth:`RingBackend.open` (a backend with its own threads bridges
with ``loop.call_soon_threadsafe``). Neither is called after :meth:`RingBackend.close` returned.
"""

from __future__ import annotations

from typing import Protocol


class RingSink(Protocol):
    """What a backend delivers to (implemented by ``RingNode``)."""

    def on_record(self, node_id: int, data: bytes, via_shm: bool) -> None:
        """Bytes published on slot ``node_id`` arrived (``via_shm``: through shared memory).

        Any thread (the backend's receive thread or the loop's); ``data`` must stay valid
        after the call returns (a copy, not a view of a transport buffer).
        """
        ...

    def on_liveliness(self, node_id: int, alive: bool) -> None:
        """Node ``node_id`` appeared (``True``) or went away (``False``)."""
        ...


class RingBackend(Protocol):
    """A ring transport for one node."""

    @property
    def has_liveliness(self) -> bool:
        """Whether :meth:`RingSink.on_liveliness` is ever called (else staleness alone)."""
        ...

    async def open(self, node_id: int, sink: RingSink) -> None:
        """Join the ring as ``node_id``: announce liveliness, start delivering to ``sink``.

        Raises :class:`~wamcell.errors.LinkError` if the transport cannot be opened.
        """
        ...

    def publish(self, data: bytes) -> None:
        """Send this node's slot value to every other node; never blocks.

        Raises :class:`~wamcell.errors.LinkClosed` after close, ``LinkError`` on failure.
        """
        ...

    async def close(self) -> None:
        """Leave the ring (peers see liveliness drop); idempotent; releases every resource."""
        ...
