"""A periodic device loop on simulated time as loop callbacks, in the place of a sleeping task.

A task that does some work, then ``await SimClock.sleep_until(t)``, costs per wake-up a future,
a timer, the future's callback waking the task one turn of the loop later, a task step and the
sleep's coroutines. :func:`sleep_between` keeps exactly the loop's side of that -- the timer at
the same time (``call_later(t - now)``, what ``asyncio.sleep`` schedules; ``call_soon`` where
the time has come, as ``sleep(0)`` yields), and the work one turn after the timer fires, where
the woken task ran -- so everything else on the loop sees the same events in the same order
(and a deterministic run stays the same run), without the task's machinery per wake-up.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable


async def sleep_between(step: Callable[[], float | None], first: float) -> None:
    """Run ``step`` at ``first`` (s, the running loop's time) and then at each time it returns,
    as a task would that slept until each; return once it returns None.

    Cancelling the awaiting task stops it at once: a step that was due runs no more. An
    exception from ``step`` ends it and is raised here, as from the task's loop.
    """
    loop = asyncio.get_running_loop()
    ended: asyncio.Future[None] = loop.create_future()
    handle: asyncio.Handle | None = None

    def due() -> None:  # the timer fired: the sleeping task would run one turn later
        nonlocal handle
        handle = loop.call_soon(turn)

    def turn() -> None:
        if not ended.done():
            try:
                t = step()
            except Exception as exc:
                ended.set_exception(exc)
                return
            if t is None:
                ended.set_result(None)
            else:
                wake(t)

    def wake(t: float) -> None:  # SimClock.sleep_until(t): asyncio.sleep(t - now, or 0)
        nonlocal handle
        delay = t - loop.time()
        handle = loop.call_later(delay, due) if delay > 0 else loop.call_soon(turn)

    wake(first)
    try:
        await ended
    finally:
        if handle is not None:
            handle.cancel()
