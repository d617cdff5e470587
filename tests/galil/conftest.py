"""Fixtures for the Galil area: an emulator served over TCP on this loop, and a raw client
that checks replies byte for byte (alignment of the stream proves no extra bytes)."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager, suppress
from dataclasses import dataclass

import pytest

from emulators.galil1816.device import EmulatorConfig, Galil1816
from emulators.galil1816.transport import TcpServer
from wamcell.clock import RealClock


class RawClient:
    """Bytes to and from a TCP emulator."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader = reader
        self.writer = writer

    async def send(self, data: bytes) -> None:
        self.writer.write(data)
        await self.writer.drain()

    async def expect(self, expected: bytes, timeout: float = 3.0) -> None:
        got = await asyncio.wait_for(self.reader.readexactly(len(expected)), timeout)
        assert got == expected, f"expected {expected!r}, got {got!r}"

    async def ask(self, data: bytes, timeout: float = 3.0) -> bytes:
        """Send one line; return the replies of its commands (``:``/``?``/``data\\r\\n:`` each)."""
        await self.send(data)
        out = b""
        for _ in range(data.count(b";") + 1):
            first = await asyncio.wait_for(self.reader.readexactly(1), timeout)
            if first not in (b":", b"?"):
                first += await asyncio.wait_for(self.reader.readuntil(b"\r\n:"), timeout)
            out += first
        return out

    async def poll(self, data: bytes, want: bytes, timeout: float = 5.0) -> None:
        """Ask ``data`` until the reply is exactly ``want`` (or fail with the last reply)."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        reply = b""
        while loop.time() < deadline:
            reply = await self.ask(data)
            if reply == want:
                return
            await asyncio.sleep(0.01)
        raise AssertionError(f"{data!r}: wanted {want!r}, last reply {reply!r}")

    async def aclose(self) -> None:
        self.writer.close()
        with suppress(ConnectionError, OSError):
            await self.writer.wait_closed()


@dataclass
class Emu:
    device: Galil1816
    server: TcpServer

    async def client(self) -> RawClient:
        reader, writer = await asyncio.open_connection("127.0.0.1", self.server.port)
        return RawClient(reader, writer)


@asynccontextmanager
async def served(config: EmulatorConfig | None = None) -> AsyncIterator[Emu]:
    """A real-time emulator on 127.0.0.1:ephemeral, stopped and cleaned up on exit."""
    device = Galil1816(RealClock(spin_s=0.0), config)
    servo = asyncio.create_task(device.run())
    server = TcpServer(device)
    await server.start()
    try:
        yield Emu(device, server)
    finally:
        await server.aclose()
        servo.cancel()
        await asyncio.gather(servo, return_exceptions=True)


@pytest.fixture
def emulator() -> Callable[..., AbstractAsyncContextManager[Emu]]:
    return served
