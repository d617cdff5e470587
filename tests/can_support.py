"""CAN test helpers shared by the driver's and the emulator's fast-path tests."""

from __future__ import annotations

from collections.abc import AsyncIterator

from wamcell.links.base import CanLink
from wamcell.protocols.frame import CanFrame


class PlainLink:
    """A CanLink in front of another that hides what it is: whoever holds it cannot tell the
    link is in memory, so it takes the plain path (the client reads in a task instead of
    listening; the emulator keeps its sender task)."""

    def __init__(self, link: CanLink) -> None:
        self._link = link

    async def send(self, frame: CanFrame) -> None:
        await self._link.send(frame)

    async def recv(self, timeout: float | None = None) -> CanFrame:
        return await self._link.recv(timeout)

    def __aiter__(self) -> AsyncIterator[CanFrame]:
        return self._link.__aiter__()

    async def aclose(self) -> None:
        await self._link.aclose()

    def __repr__(self) -> str:
        return repr(self._link)
