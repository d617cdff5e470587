"""Run an emulated controller on simulated time (shared by the Galil tests)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import TypeVar

from emulators.galil1816.device import EmulatorConfig, Galil1816
from wamcell.clock import SimClock, run_sim
from wamcell.protocols.galil import encode_reply

T = TypeVar("T")


class Sim:
    def __init__(self, device: Galil1816) -> None:
        self.device = device

    async def ex(self, text: str) -> bytes:
        """One command's reply bytes."""
        reply = await self.device.execute(text)
        return b"" if reply is None else encode_reply(reply)

    async def exs(self, *texts: str) -> list[bytes]:
        return [await self.ex(t) for t in texts]

    async def until(self, cond: Callable[[], bool], timeout: float = 120.0, step: float = 0.01) -> None:
        """Wait on simulated time until ``cond()`` (fail after ``timeout`` s)."""
        clock = self.device.clock
        deadline = clock.now() + timeout
        while not cond():
            if clock.now() > deadline:
                raise AssertionError(f"condition not met within {timeout} s: {self.device.state()}")
            await asyncio.sleep(step)
            self.device.advance()

    async def idle(self, timeout: float = 120.0) -> None:
        await self.until(lambda: not self.device.axis.moving, timeout)

    async def settle(self, seconds: float) -> None:
        await asyncio.sleep(seconds)
        self.device.advance()


def simulate(body: Callable[[Sim], Awaitable[T]], config: EmulatorConfig | None = None) -> T:
    """Run ``body`` against a fresh device on a SimEventLoop (deterministic, fast)."""

    async def main() -> T:
        device = Galil1816(SimClock(), config)
        servo = asyncio.create_task(device.run())
        try:
            return await body(Sim(device))
        finally:
            servo.cancel()
            await asyncio.gather(servo, return_exceptions=True)

    return run_sim(main())
