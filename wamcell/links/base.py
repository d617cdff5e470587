"""The two link ports. Adapters live beside this module; callers see only these."""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from typing import Protocol, runtime_checkable

from wamcell.errors import LinkError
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
class ListeningLink(Protocol):
    """Optional beside :class:`CanLink`: a link that can hand each frame to a function as it is
    delivered, in the sender's call, instead of queueing it for ``recv`` (no task woken per
    frame). The in-memory bus's nodes have it; a caller checks ``isinstance(link,
    ListeningLink) and link.listenable`` and reads with ``async for`` otherwise.

    * ``listenable``: whether :meth:`listen` may be called now (an open link that cannot fall
      behind: a node with a bounded inbox is read, so that overruns drop frames as they would);
    * ``listen(on_frame, on_end)``: frames already queued go first, then each as delivered;
      ``on_end(exc)`` once when the link closes; ``on_frame`` must not raise nor send on it;
    * ``unlisten()``: queue frames again.
    """

    @property
    def listenable(self) -> bool: ...

    def listen(self, on_frame: Callable[[CanFrame], None],
               on_end: Callable[[LinkError], None]) -> None: ...

    def unlisten(self) -> None: ...


@runtime_checkable
class ImmediateLink(Protocol):
    """Optional beside :class:`CanLink`: a link whose send can deliver at once, from a plain
    callback. ``immediate``: whether it does (no wire model to wait for); then
    ``send_nowait(frame)`` is what ``await send(frame)`` does, without a coroutine."""

    @property
    def immediate(self) -> bool: ...

    def send_nowait(self, frame: CanFrame) -> None: ...


@runtime_checkable
class CallbackLink(ListeningLink, ImmediateLink, Protocol):
    """Both: a link a device can serve entirely from loop callbacks (heard by a listener,
    answered with ``send_nowait``)."""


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
