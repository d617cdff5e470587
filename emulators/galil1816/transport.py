"""Where hosts reach the emulated controller: TCP handles and a pty "serial port".

* :class:`TcpServer` -- any number of clients on 127.0.0.1 (like the Ethernet handles of a
  DMC-41x3; a DMC-1816 sits on PCI, so TCP is how its language is emulated, ref §2.1). No
  echo on TCP (ref §2.2).
* :class:`PtyPort` -- a pseudo-terminal in raw mode whose slave path (and an optional symlink,
  e.g. ``/tmp/galilpci0``) looks like a serial port or ``/dev/galilpci0``. It is one handle
  for the device's lifetime; with EO 1 (the default) every received byte is echoed at once,
  CR and LF included, before the reply (ref §2.3; §8 Q10 chosen so).

Both feed a :class:`Session`: framing with the shared codec, one reply per command, in order.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import tty
from collections.abc import Awaitable, Callable
from pathlib import Path

from emulators.galil1816.device import Galil1816
from wamcell.protocols.galil import CommandFramer, LineOverflow, encode_reply

Writer = Callable[[bytes], Awaitable[None]]


class Session:
    """One host connection: bytes in, replies out (echo only if ``serial`` and EO 1)."""

    def __init__(self, device: Galil1816, write: Writer, *, serial: bool) -> None:
        self.device = device
        self.write = write
        self.serial = serial
        self.framer = CommandFramer(max_line=device.config.max_line)

    async def feed(self, data: bytes) -> None:
        if self.serial and self.device.interpreter.g.eo == 1:
            await self.write(data)
        for item in self.framer.feed(data):
            if isinstance(item, LineOverflow):
                reply = self.device.refuse()
            else:
                reply = await self.device.execute(item.text)
            if reply is not None:
                await self.write(encode_reply(reply))


class TcpServer:
    """Serve ``device`` on ``host:port`` (port 0 = ephemeral; see :attr:`port`)."""

    def __init__(self, device: Galil1816, host: str = "127.0.0.1", port: int = 0) -> None:
        self.device = device
        self.host = host
        self.requested_port = port
        self._server: asyncio.Server | None = None
        self._clients: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._unhook: Callable[[], None] | None = None

    @property
    def port(self) -> int:
        assert self._server is not None, "start() first"
        port: int = self._server.sockets[0].getsockname()[1]
        return port

    @property
    def url(self) -> str:
        return f"tcp://{self.host}:{self.port}"

    @property
    def clients(self) -> int:
        return len(self._clients)

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._serve, self.host, self.requested_port)
        self._unhook = self.device.on_disconnect(self.drop_clients)

    def drop_clients(self) -> None:
        for writer in list(self._clients):
            writer.close()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._tasks.add(task)
        if self.device.faults.refuse_connections:
            writer.close()
            self._tasks.discard(task)
            return
        self._clients.add(writer)

        async def write(data: bytes) -> None:
            writer.write(data)
            await writer.drain()

        session = Session(self.device, write, serial=False)
        try:
            while data := await reader.read(4096):
                await session.feed(data)
        except (ConnectionError, OSError):
            pass  # the client went away mid-reply
        finally:
            self._clients.discard(writer)
            writer.close()
            with contextlib.suppress(ConnectionError, OSError):
                await writer.wait_closed()
            self._tasks.discard(task)

    async def aclose(self) -> None:
        if self._unhook is not None:
            self._unhook()
        if self._server is not None:
            self._server.close()
            self.drop_clients()  # each handler then sees EOF and ends by itself
            if self._tasks:
                _, pending = await asyncio.wait(list(self._tasks), timeout=1.0)
                for task in pending:  # stuck in a long WT/AM: cancel
                    task.cancel()
                await asyncio.gather(*pending, return_exceptions=True)
            await self._server.wait_closed()
            self._server = None


class PtyPort:
    """A pty the device answers on; ``link`` (optional) is a symlink to its slave."""

    def __init__(self, device: Galil1816, link: str | None = None) -> None:
        self.device = device
        self.link = Path(link) if link else None
        self._master = -1
        self._slave = -1
        self._queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._task: asyncio.Task[None] | None = None
        self.path = ""

    async def start(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no kernel echo, no CR/LF translation: a plain byte pipe
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
            self.link.symlink_to(self.path)
        loop = asyncio.get_running_loop()
        loop.add_reader(self._master, self._readable)
        session = Session(self.device, self._write, serial=True)
        self._task = asyncio.create_task(self._pump(session))

    def _readable(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError:
            return  # EIO while no client holds the slave open
        if data:
            self._queue.put_nowait(data)

    async def _pump(self, session: Session) -> None:
        while True:
            await session.feed(await self._queue.get())

    async def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                await asyncio.sleep(0.001)  # the client is not reading; wait for room
                continue
            view = view[n:]

    async def aclose(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
            self._task = None
        if self._master >= 0:
            asyncio.get_running_loop().remove_reader(self._master)
            os.close(self._master)
            os.close(self._slave)
            self._master = self._slave = -1
        if self.link is not None and self.link.is_symlink():
            self.link.unlink()
