"""The two link ports. Adapters live beside this module; callers see only these."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Protocol, runtime_checkable

from wamcell.protocols.frame import CanFrame


@runtime_checkable
class CanLink(Protocol):
    """One attachment to a CAN bus.

    * ``send`` puts a frame on the bus; raises ``LinkError``/``BusOff``/``LinkClosed``.
    * ``recv`` returns the next frame sent by *another* node, in bus order; raises
      ``LinkTimeout`` after ``timeout`` seconds (``None`` = wait forever) and ``LinkClosed``
      once the link is closed.  A node never receives its own frames.
    * ``async for frame in link`` iterates ``recv()`` until the link closes.
    """

    async def send(self, frame: CanFrame) -> None: ...

    async def recv(self, timeout: float | None = None) -> CanFrame: ...

    def __aiter__(self) -> AsyncIterator[CanFrame]: ...

    async def aclose(self) -> None: ...


@runtime_checkable
class ByteStream(Protocol):
    """A bidirectional byte stream (TCP, serial, pty, in-memory).

    * ``read`` returns 1..n bytes as soon as any are available; raises ``LinkTimeout`` after
      ``timeout`` seconds and ``LinkClosed`` at end of stream (never returns ``b""``).
    * ``write`` sends all of ``data`` (and drains); raises ``LinkClosed`` if the peer is gone.
    """

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes: ...

    async def write(self, data: bytes) -> None: ...

    async def aclose(self) -> None: ...
