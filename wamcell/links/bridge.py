"""Join two CAN links: every frame received on one is sent on the other.

With it a kernel bus can be served over socketcand (``bridge(await open_can("socketcan://can0"),
server.attach())``), as the real socketcand daemon does, or two emulated buses joined.
"""

from __future__ import annotations

import asyncio

from wamcell.errors import LinkClosed
from wamcell.links.base import CanLink


async def _pump(src: CanLink, dst: CanLink) -> None:
    async for frame in src:
        await dst.send(frame)


async def bridge(a: CanLink, b: CanLink) -> None:
    """Forward a -> b and b -> a until either side closes (returns) or fails (raises).

    Cancel the task running it to stop; the links stay open (their owner closes them).
    """
    pumps = [asyncio.create_task(_pump(a, b)), asyncio.create_task(_pump(b, a))]
    try:
        await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in pumps:
            task.cancel()
        results = await asyncio.gather(*pumps, return_exceptions=True)
    for result in results:
        if isinstance(result, BaseException) and not isinstance(result, LinkClosed | asyncio.CancelledError):
            raise result
