"""In-memory links for one-process tests and the deterministic simulated-time runner.

* :class:`MemoryBus` -- a loop-native CAN bus (no threads). ``bus.attach(name)`` returns a
  :class:`MemoryCanLink` (a :class:`~wamcell.links.base.CanLink`). A node never receives its
  own frames; every other attached node receives every frame, in send order, stamped with
  the bus clock (the running loop's time by default, so virtual time on a
  :class:`~wamcell.clock.SimEventLoop`).
* Optional timing: with ``bit_rate`` set, the bus is one shared wire. A frame occupies it for
  :func:`frame_bits` / ``bit_rate`` seconds; ``send`` returns when the frame is on the wire
  (like a controller's TX-complete), it is delivered at the end of its transmission, and
  frames waiting for the wire win arbitration by lowest id (ties: send order), as on CAN.
* Taps: ``bus.add_tap(fn)`` calls ``fn(frame, sender_name)`` for every frame at delivery, so a
  logger or an emulator's timing/fault model can observe all traffic (a frame a tap sees has
  its delivery timestamp). A plain observer link is just another ``attach()``.
* Listeners: ``link.listen(on_frame, on_end)`` hands a node's frames to a plain function as
  they are delivered (no task woken per frame); its reader is then that function.
* Faults: ``MemoryBus(fault=fn)`` lets ``fn(frame, sender)`` drop, duplicate or corrupt
  each frame before anyone (taps included) sees it.
* :func:`memory_stream_pair` -- two connected in-memory :class:`~wamcell.links.base.ByteStream`
  ends (the Galil link of one-process tests).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable, Sequence

from wamcell.clock import LoopTime
from wamcell.errors import LinkClosed, LinkError, LinkTimeout
from wamcell.links.inbox import FrameInbox
from wamcell.protocols.frame import CanFrame

#: ``fn(frame, sender_name)`` called once per frame at delivery.
Tap = Callable[[CanFrame, str], None]
#: ``fn(frame, sender_name) -> frames to deliver instead``: ``()`` drops, ``(f, f)``
#: duplicates, a changed frame corrupts (STYLE 7). Reordering and delay belong to the device
#: or to a task that holds frames back; the bus keeps its one order.
Fault = Callable[[CanFrame, str], Sequence[CanFrame]]


def frame_bits(frame: CanFrame, *, stuffing: bool = False) -> int:
    """Bits a classic base-format data frame occupies on the wire, including the 3-bit
    interframe space: 47 fixed + 8 per data byte; with ``stuffing`` the worst-case stuff bits
    over the 34 + 8n stuffable bits are added (one per 4 after the first 5)."""
    bits = 47 + 8 * frame.dlc
    if stuffing:
        bits += (34 + 8 * frame.dlc - 1) // 4
    return bits


class MemoryBus:
    """One in-memory CAN bus; see the module docstring for the delivery contract.

    ``clock`` returns the current time in s for timestamps (default: the running loop's
    ``time()``). ``rx_capacity`` bounds each node's receive queue (oldest dropped, counted
    in ``link.overruns``). ``bit_rate`` (bit/s) turns on the wire-time model. ``fault``
    rewrites each frame into what is delivered (see :data:`Fault`).
    """

    def __init__(self, name: str = "memory", *, clock: Callable[[], float] | None = None,
                 rx_capacity: int | None = None, bit_rate: float | None = None,
                 stuffing: bool = False, fault: Fault | None = None) -> None:
        if bit_rate is not None and bit_rate <= 0:
            raise ValueError(f"bit_rate must be > 0 bit/s, got {bit_rate}")
        self.name = name
        self.rx_capacity = rx_capacity
        self.bit_rate = bit_rate
        self.stuffing = stuffing
        self._clock = clock
        #: the time source, s: ``clock``, or the running loop's time (see LoopTime)
        self._now: Callable[[], float] = clock if clock is not None else LoopTime()
        self.fault = fault
        self._nodes: list[MemoryCanLink] = []
        self._taps: list[Tap] = []
        #: the taps as a delivery sees them (a copy: a tap may add or remove taps)
        self._tapping: tuple[Tap, ...] = ()
        self._pending: list[tuple[int, int, CanFrame, MemoryCanLink, asyncio.Future[None]]] = []
        self._seq = 0
        self._busy = False
        self.frames_sent = 0

    # -- membership
    def attach(self, name: str = "", *, rx_capacity: int | None = None) -> MemoryCanLink:
        """A new node on this bus; it receives every frame sent from now on by others."""
        cap = self.rx_capacity if rx_capacity is None else rx_capacity
        link = MemoryCanLink(self, name or f"node{len(self._nodes)}", cap)
        self._nodes.append(link)
        return link

    def _detach(self, link: MemoryCanLink) -> None:
        if link in self._nodes:
            self._nodes.remove(link)

    @property
    def nodes(self) -> tuple[MemoryCanLink, ...]:
        return tuple(self._nodes)

    def add_tap(self, tap: Tap) -> None:
        self._taps.append(tap)
        self._tapping = tuple(self._taps)

    def remove_tap(self, tap: Tap) -> None:
        self._taps.remove(tap)
        self._tapping = tuple(self._taps)

    async def aclose(self) -> None:
        """Close every attached node."""
        for link in list(self._nodes):
            await link.aclose()

    def now(self) -> float:
        return self._now()

    # -- transmission
    async def _send(self, link: MemoryCanLink, frame: CanFrame) -> None:
        if self.bit_rate is None:
            self._deliver(link, frame)
            return
        fut = asyncio.get_running_loop().create_future()
        self._seq += 1
        self._pending.append((frame.can_id, self._seq, frame, link, fut))
        if not self._busy:
            self._start_next()
        await fut

    def _start_next(self) -> None:
        live = [p for p in self._pending if not p[4].done()]  # drop sends whose caller gave up
        self._pending = live
        if not live:
            self._busy = False
            return
        live.sort(key=lambda p: (p[0], p[1]))  # arbitration: lowest id wins
        entry = live.pop(0)
        self._busy = True
        assert self.bit_rate is not None
        duration = frame_bits(entry[2], stuffing=self.stuffing) / self.bit_rate
        asyncio.get_running_loop().call_later(duration, self._finish, entry)

    def _finish(self, entry: tuple[int, int, CanFrame, MemoryCanLink, asyncio.Future[None]]) -> None:
        _, _, frame, link, fut = entry
        if not fut.done():
            fut.set_result(None)
        if not link.closed:
            self._deliver(link, frame)
        self._start_next()

    def _deliver(self, sender: MemoryCanLink, frame: CanFrame) -> None:
        self.frames_sent += 1
        if self.fault is not None:
            frames = self.fault(frame, sender.name)
            now = self._now()
            for sent in frames:
                self._hand_out(sender, sent.restamped(now))
            return
        stamped = frame.restamped(self._now())
        for node in self._nodes:
            if node is not sender:
                node._push(stamped)
        for tap in self._tapping:
            tap(stamped, sender.name)

    def _hand_out(self, sender: MemoryCanLink, stamped: CanFrame) -> None:
        """One delivered frame to every other node, then to the taps there are now."""
        for node in self._nodes:
            if node is not sender:
                node._push(stamped)
        for tap in self._tapping:
            tap(stamped, sender.name)


class MemoryCanLink:
    """One node of a :class:`MemoryBus` (implements :class:`~wamcell.links.base.CanLink`)."""

    def __init__(self, bus: MemoryBus, name: str, rx_capacity: int | None) -> None:
        self.bus = bus
        self.name = name
        self.inbox = FrameInbox(f"{bus.name}/{name}", rx_capacity)
        #: where a delivered frame goes: the inbox, or a listener (:meth:`listen`)
        self._push: Callable[[CanFrame], None] = self.inbox.push
        self._on_end: Callable[[LinkError], None] | None = None

    @property
    def closed(self) -> bool:
        return self.inbox.ended

    @property
    def overruns(self) -> int:
        return self.inbox.overruns

    def __repr__(self) -> str:
        return f"<MemoryCanLink {self.bus.name}/{self.name}{' closed' if self.closed else ''}>"

    @property
    def listenable(self) -> bool:
        """Whether :meth:`listen` may be called: open, and no ``rx_capacity`` (see there)."""
        return not self.closed and self.inbox.capacity is None

    @property
    def immediate(self) -> bool:
        """Whether a send delivers at once (no ``bit_rate`` wire model): then
        :meth:`send_nowait` may be called from a plain callback, without a task."""
        return self.bus.bit_rate is None

    async def send(self, frame: CanFrame) -> None:
        if self.closed:
            raise LinkClosed(f"{self.inbox.name}: link is closed")
        await self.bus._send(self, frame)

    def send_nowait(self, frame: CanFrame) -> None:
        """What ``await send(frame)`` does on an :attr:`immediate` bus, without a coroutine:
        delivered to every other node and tap before it returns. ``LinkClosed`` if closed;
        ``RuntimeError`` on a bus with a wire model (its sends wait for the wire)."""
        if self.closed:
            raise LinkClosed(f"{self.inbox.name}: link is closed")
        if self.bus.bit_rate is not None:
            raise RuntimeError(f"{self.inbox.name}: the bus models wire time; await send()")
        self.bus._deliver(self, frame)

    async def recv(self, timeout: float | None = None) -> CanFrame:
        return await self.inbox.recv(timeout)

    def __aiter__(self) -> AsyncIterator[CanFrame]:
        return self.inbox.iterate()

    def listen(self, on_frame: Callable[[CanFrame], None], on_end: Callable[[LinkError], None]) -> None:
        """Hand each frame to ``on_frame`` as it is delivered -- in the sender's call, at the
        same instant, no task woken -- instead of queueing it for ``recv``/``async for``
        (frames queued already go first, in order). ``on_end(exc)`` once when the link closes.
        ``on_frame`` must not raise (it runs inside another node's send) nor send on this bus.
        :meth:`unlisten` goes back to queueing. ``LinkClosed`` if closed; ``ValueError`` on a
        node with an ``rx_capacity`` (its reader falling behind drops frames: a listener
        never falls behind, so it would not)."""
        if self.closed:
            raise LinkClosed(f"{self.inbox.name}: link is closed")
        if self.inbox.capacity is not None:
            raise ValueError(f"{self.inbox.name}: a node with an rx_capacity is read, not listened to")
        while (frame := self.inbox.recv_nowait()) is not None:
            on_frame(frame)
        self._push, self._on_end = on_frame, on_end

    def unlisten(self) -> None:
        """Queue delivered frames again (after :meth:`listen`)."""
        self._push, self._on_end = self.inbox.push, None

    async def aclose(self) -> None:
        self.bus._detach(self)
        exc = LinkClosed(f"{self.inbox.name}: link is closed")
        self.inbox.shut(exc)
        on_end = self._on_end
        self.unlisten()
        if on_end is not None:
            on_end(exc)


# --------------------------------------------------------------------------- byte streams


class MemoryStream:
    """One end of an in-memory byte stream (implements :class:`~wamcell.links.base.ByteStream`).

    ``write`` appends to the peer's buffer (unbounded) and never blocks; ``read`` returns up
    to ``n`` buffered bytes. Closing either end: the peer reads what is buffered, then
    ``LinkClosed``; writing to a closed stream or peer raises ``LinkClosed``.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.peer: MemoryStream | None = None
        self._buf = bytearray()
        self._eof = False  # peer closed: no more data will arrive
        self._closed = False
        self._waiters: list[asyncio.Future[None]] = []

    def _feed(self, data: bytes) -> None:
        self._buf += data
        self._wake()

    def _wake(self) -> None:
        waiters, self._waiters = self._waiters, []
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes:
        if n <= 0:
            raise ValueError(f"read size must be >= 1, got {n}")
        if timeout is None:  # no deadline: no timeout context (it would schedule nothing)
            if not self._buf:
                await self._arrival()
        else:
            try:
                async with asyncio.timeout(timeout):
                    await self._arrival()
            except TimeoutError:
                raise LinkTimeout(f"{self.name}: no data within {timeout} s") from None
        data = bytes(self._buf[:n])
        del self._buf[:n]
        return data

    async def _arrival(self) -> None:
        """Wait until there is data; LinkClosed once this end or the peer has closed."""
        while not self._buf:
            if self._closed or self._eof:
                raise LinkClosed(f"{self.name}: stream closed")
            fut = asyncio.get_running_loop().create_future()
            self._waiters.append(fut)
            await fut

    async def write(self, data: bytes) -> None:
        peer = self.peer
        if self._closed or peer is None or peer._closed:
            raise LinkClosed(f"{self.name}: stream closed")
        if data:
            peer._feed(bytes(data))

    async def aclose(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._buf.clear()
        self._wake()
        if self.peer is not None:
            self.peer._eof = True
            self.peer._wake()


def memory_stream_pair(name: str = "memory") -> tuple[MemoryStream, MemoryStream]:
    """Two connected in-memory byte streams: what one writes, the other reads."""
    a, b = MemoryStream(f"{name}/a"), MemoryStream(f"{name}/b")
    a.peer, b.peer = b, a
    return a, b
