"""Where hosts reach the emulated controller: any ByteStream, TCP handles, a pty port.

* :func:`serve` -- answer one host over any :class:`~wamcell.links.base.ByteStream` (TCP,
  pty, or ``wamcell.links.memory_stream_pair`` for one-process tests on simulated time):
  framing with the shared codec, each command executed and answered as its terminator
  (``;``, CR, LF) arrives, in order. At most :data:`COMMANDS_PER_TURN` commands per turn of the
  event loop, their replies in one write, so a client that pipelines thousands of commands
  cannot hold the controller from the others. Whatever goes
  wrong inside a command becomes ``?`` (and one log line), never the end of the connection.
* :class:`TcpServer` -- clients on 127.0.0.1 (like the Ethernet handles of a DMC-41x3; a
  DMC-1816 sits on PCI, so TCP is how its language is emulated, ref §2.1). No echo on TCP
  (ref §2.2). Fair and bounded (``EmulatorConfig``): at most ``max_clients`` at once (more
  are closed at once), a client silent for ``idle_timeout_s`` is closed, and one that lets
  more than ``max_output_bytes`` of replies pile up unread is dropped -- each with one log
  line. Its socket send buffer is kept small (:data:`SNDBUF`) so that the bound is real.
* :class:`PtyPort` -- a raw pty whose slave path (and an optional symlink, e.g.
  ``/tmp/galilpci0``) looks like a serial port or ``/dev/galilpci0``. It is one handle for
  the device's lifetime; with EO 1 (the default) every received byte is echoed at once, CR and
  LF included, before the reply (ref §2.3; §8 Q10 chosen so).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from typing import Final

from emulators.galil1816.device import CLIENT_GONE, Galil1816
from emulators.galil1816.interpreter import Wait
from wamcell.errors import LinkClosed, LinkTimeout
from wamcell.links.base import ByteStream
from wamcell.links.stream import AsyncioStream, PtyStream, StreamServer, open_pty
from wamcell.protocols.galil import (
    CommandFramer,
    CommandItem,
    Download,
    ErrorCode,
    LineOverflow,
    RawCommand,
    Reply,
    encode_reply,
)

log = logging.getLogger(__name__)

#: commands answered in one turn of the event loop before the other clients get theirs (a
#: cycle's ``TPX;PA`` is answered in one turn and one write; a client pipelining thousands of
#: commands still cannot hold the controller)
COMMANDS_PER_TURN: Final = 2

#: SO_SNDBUF of client sockets, bytes: how much of a stalled client's replies the kernel holds
#: besides the ``max_output_bytes`` the server buffers itself.
SNDBUF: Final = 65536


async def serve(device: Galil1816, stream: ByteStream, *, serial: bool = False,
                idle_timeout_s: float = 0.0) -> None:
    """Answer the host on ``stream`` until it closes (returns then; never raises LinkClosed).

    ``serial`` enables the EO echo. A closed stream mid-reply simply ends the session; so does
    ``idle_timeout_s`` (> 0) without a byte from the host (logged).
    """
    framer = CommandFramer(max_line=device.config.max_line)
    gone = getattr(stream, "gone", None)
    if gone is not None:
        CLIENT_GONE.set(gone)  # this session's task (and its context) only
    try:
        while True:
            try:
                data = await stream.read(4096, timeout=idle_timeout_s or None)
            except LinkTimeout:
                log.warning("galil1816: closing %s: idle for %g s", _name(stream), idle_timeout_s)
                return
            if serial and device.interpreter.g.eo == 1:
                await stream.write(data)
            out = bytearray()
            for n, item in enumerate(framer.feed(data), 1):
                if type(item) is RawCommand and not device.reply_delay_s() > 0:
                    reply = _answer_now(device, item)
                    if isinstance(reply, Wait):
                        reply = await _answer(device, item, reply)
                else:
                    reply = await _answer(device, item)
                if reply is not None:
                    out += encode_reply(reply)
                if n % COMMANDS_PER_TURN == 0:  # the other clients get their turn
                    await stream.write(bytes(out))
                    out.clear()
                    await asyncio.sleep(0)
            if out:  # the replies of one read in one write (TPX;PA: one reply segment)
                await stream.write(bytes(out))
                await asyncio.sleep(0)
    except LinkClosed:
        return


async def _answer(device: Galil1816, item: CommandItem, ran: Reply | Wait | None = None) -> Reply | None:
    """The reply to ``item`` (None when muted); ``ran`` is the result of the command if it has
    already run (:func:`_answer_now`'s Wait)."""
    try:
        if isinstance(item, LineOverflow):
            return device.refuse()
        if isinstance(item, Download):
            return await device.download(item)
        return await device.finish(device.run_command(item.text) if ran is None else ran)
    except LinkClosed:
        raise  # the client left during a trip point: the session ends (serve returns)
    except Exception as exc:
        _failed(item, exc)
        return device.refuse(ErrorCode.UNRECOGNIZED)


def _answer_now(device: Galil1816, item: RawCommand) -> Reply | Wait | None:
    """:func:`_answer` of a command with no reply delay, without its coroutines (a cycle's
    ``TPX`` and ``PA n``): the reply (None when muted), or the command's :class:`Wait` when it
    holds its ``:`` (it has run: the caller gives it to ``_answer``). :meth:`Galil1816.finish`
    would neither wait nor sleep for the others, so this is its reply, at the same turn."""
    try:
        result = device.run_command(item.text)
    except LinkClosed:
        raise
    except Exception as exc:
        _failed(item, exc)
        return device.refuse(ErrorCode.UNRECOGNIZED)
    if isinstance(result, Wait):
        return result
    return None if device.faults.mute else result


def _failed(item: CommandItem, exc: Exception) -> None:
    log.error("galil1816: %r failed inside the emulator: %s: %s", item, type(exc).__name__, exc)


def _name(stream: ByteStream) -> str:
    return str(getattr(stream, "name", stream))


class _Bounded:
    """A TCP client's stream whose unread replies are bounded: writes never wait for the
    client; past ``limit`` bytes buffered the client is dropped (logged, LinkClosed)."""

    def __init__(self, stream: AsyncioStream, limit: int) -> None:
        self.stream = stream
        self.name = stream.name
        self.limit = limit

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes:
        return await self.stream.read(n, timeout)

    def gone(self) -> bool:
        """The client has closed its side or the connection is lost (seen without reading:
        the transport keeps filling the reader, which records the end of the stream)."""
        reader = self.stream.reader
        return self.stream.writer.is_closing() or bool(getattr(reader, "_eof", False)) or \
            reader.exception() is not None

    async def write(self, data: bytes) -> None:
        writer = self.stream.writer
        if writer.is_closing():
            raise LinkClosed(f"{self.name}: stream closed")
        pending = writer.transport.get_write_buffer_size()
        if pending + len(data) > self.limit:
            log.warning("galil1816: dropping %s: %d bytes of replies unread (limit %d)",
                        self.name, pending + len(data), self.limit)
            writer.transport.abort()
            raise LinkClosed(f"{self.name}: dropped, {pending} bytes unread")
        writer.write(data)

    async def aclose(self) -> None:
        await self.stream.aclose()


class TcpServer:
    """Serve ``device`` on ``host:port`` (port 0 = ephemeral; see :attr:`port`)."""

    def __init__(self, device: Galil1816, host: str = "127.0.0.1", port: int = 0) -> None:
        self.device = device
        self._server = StreamServer(self._handle, host, port)
        self._streams: set[AsyncioStream] = set()
        self._unhook = device.on_disconnect(self.drop_clients)

    @property
    def host(self) -> str:
        return self._server.host

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def url(self) -> str:
        return self._server.url

    @property
    def clients(self) -> int:
        return len(self._streams)

    async def start(self) -> None:
        await self._server.start()

    def drop_clients(self) -> None:
        """Close every connection now (the "disconnect" fault)."""
        for stream in list(self._streams):
            stream.writer.close()

    async def _handle(self, stream: AsyncioStream) -> None:
        if self.device.faults.refuse_connections:
            return  # StreamServer closes it
        config = self.device.config
        if len(self._streams) >= config.max_clients:
            log.warning("galil1816: refusing %s: already %d clients (max_clients)", stream.name,
                        len(self._streams))
            return
        sock = stream.writer.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SNDBUF)
        self._streams.add(stream)
        try:
            bounded = _Bounded(stream, config.max_output_bytes)
            await serve(self.device, bounded, idle_timeout_s=config.idle_timeout_s)
        finally:
            self._streams.discard(stream)

    async def aclose(self) -> None:
        self._unhook()
        await self._server.aclose()


class PtyPort:
    """A pty the device answers on; ``link`` (optional) is a symlink to its slave."""

    def __init__(self, device: Galil1816, link: str | None = None) -> None:
        self.device = device
        self.link = link
        self.path = ""
        self._stream: PtyStream | None = None
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        self._stream, self.path = open_pty(self.link)
        self._task = asyncio.create_task(serve(self.device, self._stream, serial=True))

    async def aclose(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        if self._stream is not None:
            await self._stream.aclose()
            self._stream = None
