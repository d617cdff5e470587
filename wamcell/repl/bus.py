"""Request/reply matching on a CAN link, with timing, for the console.

One task reads the link. Each received frame goes first to the requests that wait for it
(a request registers what it waits for *before* its frames are sent, STYLE 12, so a fast
reply is never missed); frames nobody waits for go to the ``unclaimed`` callback, which the
CAN session uses for live sniffing. Arrival times are taken on ``time.perf_counter`` when
the frame comes off the link, so a reply's timing is "ms since the request was sent".
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from wamcell.errors import LinkClosed, LinkError
from wamcell.links.base import CanLink
from wamcell.protocols.frame import CanFrame

Match = Callable[[CanFrame], bool]


@dataclass(frozen=True, slots=True)
class Reply:
    """A received frame and its delay after the request, ms."""

    frame: CanFrame
    ms: float


@dataclass(eq=False)
class _Waiter:
    match: Match
    count: int | None
    sent_at: float = 0.0
    replies: list[Reply] = field(default_factory=list)
    done: asyncio.Event = field(default_factory=asyncio.Event)

    def offer(self, frame: CanFrame, now: float) -> bool:
        if self.done.is_set() or not self.match(frame):
            return False
        self.replies.append(Reply(frame, (now - self.sent_at) * 1000.0))
        if self.count is not None and len(self.replies) >= self.count:
            self.done.set()
        return True


class BusMonitor:
    """Owns the receive loop of one :class:`CanLink` for the lifetime of a session."""

    def __init__(self, link: CanLink, unclaimed: Callable[[CanFrame, float], None]) -> None:
        self._link = link
        self._unclaimed = unclaimed
        self._waiters: list[_Waiter] = []
        self._task: asyncio.Task[None] | None = None
        self._closed: BaseException | None = None
        self.t0 = time.perf_counter()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="repl-bus-rx")

    async def aclose(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    async def _run(self) -> None:
        try:
            while True:
                frame = await self._link.recv()
                now = time.perf_counter()
                claimed = False
                for waiter in self._waiters:
                    claimed = waiter.offer(frame, now) or claimed
                if not claimed:
                    self._unclaimed(frame, now)
        except LinkError as exc:  # closed, bus-off: every later request fails with LinkClosed
            self._closed = exc
            for waiter in self._waiters:
                waiter.done.set()

    async def send(self, frames: Sequence[CanFrame]) -> float:
        """Send frames in order; returns the perf_counter time just before the first."""
        self._check_open()
        start = time.perf_counter()
        for frame in frames:
            await self._link.send(frame)
        return start

    async def request(
        self, frames: Sequence[CanFrame], match: Match, count: int | None, timeout: float
    ) -> list[Reply]:
        """Send ``frames`` and collect matching replies until ``count`` arrived or ``timeout`` s.

        ``count=None`` collects for the whole window (a group request to unknown members).
        Returns the replies in arrival order; fewer than ``count`` means some never came.
        Raises ``LinkClosed`` if the link closed before or while waiting.
        """
        waiter = _Waiter(match, count)
        self._waiters.append(waiter)
        try:
            self._check_open()
            waiter.sent_at = time.perf_counter()
            for frame in frames:
                await self._link.send(frame)
            if count != 0:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(waiter.done.wait(), timeout)
        finally:
            self._waiters.remove(waiter)
        self._check_open()
        return waiter.replies

    def _check_open(self) -> None:
        if self._closed is not None:
            raise LinkClosed(f"CAN link closed: {self._closed}")
