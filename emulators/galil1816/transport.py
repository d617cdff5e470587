"""Where hosts reach the emulated controller: any ByteStream, TCP handles, a pty port.

* :func:`serve` -- answer one host over any :class:`~wamcell.links.base.ByteStream` (TCP,
  pty, or ``wamcell.links.memory_stream_pair`` for one-process tests on simulated time):
  framing with the shared codec, one reply per command, in order.
* :class:`TcpServer` -- any number of clients on 127.0.0.1 (like the Ethernet handles of a
  DMC-41x3; a DMC-1816 sits on PCI, so TCP is how its language is emulated, ref §2.1). No
  echo on TCP (ref §2.2).
* :class:`PtyPort` -- a raw pty whose slave path (and an optional symlink, e.g.
  ``/tmp/galilpci0``) looks like a serial port or ``/dev/galilpci0``. It is one handle for
  the device's lifetime; with EO 1 (the default) every received byte is echoed at once, CR and
  LF included, before the reply (ref §2.3; §8 Q10 chosen so).
"""

from __future__ import annotations

import asyncio
import contextlib

from emulators.galil1816.device import Galil1816
from wamcell.errors import LinkClosed
from wamcell.links.base import ByteStream
from wamcell.links.stream import AsyncioStream, PtyStream, StreamServer, open_pty
from wamcell.protocols.galil import CommandFramer, LineOverflow, encode_reply


async def serve(device: Galil1816, stream: ByteStream, *, serial: bool = False) -> None:
    """Answer the host on ``stream`` until it closes (returns then; never raises LinkClosed).

    ``serial`` enables the EO echo. A closed stream mid-reply simply ends the session.
    """
    framer = CommandFramer(max_line=device.config.max_line)
    try:
        while True:
            data = await stream.read(4096)
            if serial and device.interpreter.g.eo == 1:
                await stream.write(data)
            for item in framer.feed(data):
                reply = device.refuse() if isinstance(item, LineOverflow) else await device.execute(item.text)
                if reply is not None:
                    await stream.write(encode_reply(reply))
    except LinkClosed:
        return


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
        self._streams.add(stream)
        try:
            await serve(self.device, stream)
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
