"""Request/reply plumbing over one CAN link: GET, SET, directed GET P, with reply matching.

One receiver task reads the link (on an in-memory link, a listener handles each frame as
it is delivered). Replies are matched like libbarrett's per-id FIFOs, by
(sender, property) in request order; the future is registered *before* the request is sent
(STYLE 12). Frames nobody waits for are counted as ``stale`` (a late enumeration reply, a
duplicate) and dropped -- unlike libbarrett they cannot poison the next request. The safety
board broadcast 0x540 is discarded as libbarrett does (reference §1.5).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import Callable

from wamcell.clock import Clock
from wamcell.errors import LinkClosed, LinkError, LinkTimeout, ProtocolError
from wamcell.links.base import CanLink, ListeningLink
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import (
    SAFETY_BROADCAST_ID,
    FtFrame,
    PropertyReply,
    make_get,
    make_set,
    parse_ft,
    parse_reply,
    position_of,
)
from wamcell.protocols.puck.properties import UNKNOWN, PropertyTable

#: ``hook(sender, counts, t)``: a position reply's puck, its 22-bit counts and when it came (s);
#: True if the hook took it
PositionHook = Callable[[int, int, float], bool]


class PuckClient:
    """GET/SET over ``link``; ``tables[node]`` names properties (Unknown table until set)."""

    def __init__(self, link: CanLink, clock: Clock, *, reply_timeout: float = 1.0, retries: int = 0) -> None:
        self.link = link
        self.clock = clock
        self.reply_timeout = reply_timeout
        #: a blocking GET that times out is sent again this many times (a lost request)
        self.retries = retries
        self.retried = 0
        self.tables: dict[int, PropertyTable] = {}
        self.on_position: PositionHook | None = None
        self.stale = 0
        self.bad_frames = 0
        self.broadcasts = 0
        self.ft: dict[int, FtFrame] = {}
        self.failure: LinkError | None = None
        self._waiters: dict[tuple[int, int], deque[asyncio.Future[int]]] = {}
        self._pos_waiters: dict[int, deque[asyncio.Future[int]]] = {}
        self._task: asyncio.Task[None] | None = None
        self._listening = False
        #: GET frames by (node, property id), built once (a poll sends the same one per cycle)
        self._gets: dict[tuple[int, int], CanFrame] = {}

    # --- lifecycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Start receiving: a task reading the link, or on a link that can be listened to (the
        in-memory bus's, :class:`~wamcell.links.base.ListeningLink`) a listener that handles
        each frame as it is delivered (the same handling at the same instant, without a task
        woken per frame)."""
        if self._task is not None or self._listening:
            return
        if isinstance(self.link, ListeningLink) and self.link.listenable:
            self.link.listen(self._on_frame, self._ended)
            self._listening = True
        else:
            self._task = asyncio.create_task(self._receive(), name="puck-client-rx")

    async def aclose(self) -> None:
        if self._listening:
            assert isinstance(self.link, ListeningLink)
            self.link.unlisten()
            self._listening = False
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    def table(self, node: int) -> PropertyTable:
        return self.tables.get(node, UNKNOWN)

    def prop_id(self, node: int, prop: str | int) -> int:
        return prop if isinstance(prop, int) else self.table(node).id_of(prop)

    # --- receiving -------------------------------------------------------------------------
    async def _receive(self) -> None:
        try:
            async for frame in self.link:
                self._on_frame(frame)
            self._fail(LinkClosed(f"{self.link!r}: closed"))
        except LinkError as e:
            self._fail(e)

    def _ended(self, exc: LinkError) -> None:
        """The listened link ended: what :meth:`_receive` makes of the end of its frames."""
        self._fail(LinkClosed(f"{self.link!r}: closed") if isinstance(exc, LinkClosed) else exc)

    def _fail(self, exc: LinkError) -> None:
        self.failure = exc
        for q in (*self._waiters.values(), *self._pos_waiters.values()):
            for fut in q:
                if not fut.done():
                    fut.set_exception(exc)
        self._waiters.clear()
        self._pos_waiters.clear()

    def _on_frame(self, frame: CanFrame) -> None:
        can_id = frame.can_id
        if can_id == SAFETY_BROADCAST_ID:
            self.broadcasts += 1
            return
        group = can_id & 0x1F
        try:
            if group == 3:
                self._on_position(*position_of(frame))
            elif group == 6:
                self._on_reply(parse_reply(frame))
            elif group in (10, 11, 12):
                ft = parse_ft(frame)
                self.ft[int(ft.channel)] = ft
            else:
                self.stale += 1
        except ProtocolError:
            self.bad_frames += 1

    def _on_position(self, sender: int, position: int) -> None:
        hook = self.on_position
        if hook is not None and hook(sender, position, self.clock.now()):
            return
        if not _resolve(self._pos_waiters.get(sender), position):
            self.stale += 1

    def _on_reply(self, reply: PropertyReply) -> None:
        if not _resolve(self._waiters.get((reply.sender, reply.prop_id)), reply.value):
            self.stale += 1

    # --- requests ----------------------------------------------------------------------------
    def _check(self) -> None:
        if self.failure is not None:
            raise self.failure

    async def send(self, frame: CanFrame) -> None:
        self._check()
        await self.link.send(frame)

    async def request(self, node: int, prop: str | int) -> asyncio.Future[int]:
        """Send GET ``prop`` to ``node``; the returned future gets the value (not awaited)."""
        pid = self.prop_id(node, prop)
        fut: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        key = (node, pid)
        self._waiters.setdefault(key, deque()).append(fut)
        try:
            frame = self._gets.get(key)
            if frame is None:
                frame = self._gets[key] = make_get(node, pid)  # raises for a bad node or id
            await self.send(frame)
        except BaseException:
            self._forget(self._waiters, (node, pid), fut)
            raise
        return fut

    async def get(self, node: int, prop: str | int, timeout: float | None = None,
                  retries: int | None = None) -> int:
        """Blocking GET, sent again up to ``retries`` times (default :attr:`retries`) on a
        timeout of ``timeout`` s each (default reply_timeout); then :class:`LinkTimeout`."""
        attempts = 1 + (self.retries if retries is None else retries)
        for attempt in range(attempts):
            fut = await self.request(node, prop)
            try:
                return await self._await(fut, self._waiters, (node, self.prop_id(node, prop)),
                                         timeout, f"puck {node}: no reply to GET {prop}")
            except LinkTimeout:
                if attempt == attempts - 1:
                    raise
                self.retried += 1
        raise AssertionError("unreachable")  # pragma: no cover

    async def try_get(self, node: int, prop: str | int, timeout: float) -> int | None:
        """One GET with a short window; ``None`` if nothing arrived (e.g. enumeration probes)."""
        try:
            return await self.get(node, prop, timeout, retries=0)
        except LinkTimeout:
            return None

    async def get_position(self, node: int, timeout: float | None = None) -> int:
        """Directed GET P: the packed group-3 reply's counts (22-bit, sign-extended)."""
        fut: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._pos_waiters.setdefault(node, deque()).append(fut)
        await self.send(make_get(node, self.prop_id(node, "P")))
        return await self._await(fut, self._pos_waiters, node, timeout, f"puck {node}: no reply to GET P")

    async def set(self, node: int, prop: str | int, value: int, *, group: bool = False) -> None:
        """SET (DLC 6, as libbarrett). No reply exists; verify with a GET where it matters."""
        # group SETs name properties in puck 1's table (libbarrett checks members agree)
        await self.send(make_set(node, self.prop_id(1 if group else node, prop), value, group=group))

    async def _await(self, fut: asyncio.Future[int], where: dict, key: object,  # type: ignore[type-arg]
                     timeout: float | None, what: str) -> int:
        t = self.reply_timeout if timeout is None else timeout
        try:
            async with asyncio.timeout(t):
                return await fut
        except TimeoutError:
            self._forget(where, key, fut)
            raise LinkTimeout(f"{what} within {t * 1e3:.1f} ms") from None

    @staticmethod
    def _forget(where: dict, key: object, fut: asyncio.Future[int]) -> None:  # type: ignore[type-arg]
        q = where.get(key)
        if q is not None:
            with contextlib.suppress(ValueError):
                q.remove(fut)
        fut.cancel()


def _resolve(q: deque[asyncio.Future[int]] | None, value: int) -> bool:
    while q:
        fut = q.popleft()
        if not fut.done():
            fut.set_result(value)
            return True
    return False
