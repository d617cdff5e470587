"""Byte streams (the Galil's DMC link) as :class:`~wamcell.links.base.ByteStream`.

``open_stream(url)``::

    tcp://192.168.1.10:23            TCP (asyncio; TCP_NODELAY is asyncio's default)
    serial:///dev/ttyUSB0?baud=115200&rtscts=1
    pty:///tmp/galil-left            the same as the bare path (a pty slave, e.g. an emulator's)
    /dev/ttyUSB0, /tmp/galil-left    a path: a tty (serial port, pty slave) is configured with
                                     pyserial (raw, 8N1, ``baud`` default 115200 as gclib,
                                     galil reference §2.3); any other character device
                                     (``/dev/galilpci0``) is used as it is

A malformed URL raises :class:`~wamcell.errors.ConfigError`; failing to open raises
:class:`~wamcell.errors.LinkError`. File descriptors are non-blocking and watched with
``loop.add_reader``/``add_writer``: no thread, no blocking call on the loop.

Also: :class:`AsyncioStream` adapts an asyncio (StreamReader, StreamWriter) pair, e.g. in a
server; :class:`StreamServer` serves each TCP connection to a handler as a ByteStream;
:func:`open_pty` makes a pty for an emulator's ``--pty PATH``. In-memory pairs are
:func:`wamcell.links.memory.memory_stream_pair`.

One reader and one writer at a time per stream (the DMC protocol is request/reply).
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import os
import pathlib
import termios
import tty
import urllib.parse
from collections.abc import Awaitable, Callable

import serial

from wamcell.errors import ConfigError, LinkClosed, LinkError, LinkTimeout

log = logging.getLogger(__name__)

DEFAULT_BAUD = 115200
#: errno values that mean "the other end has gone" on sockets, ttys and ptys.
_GONE = frozenset({errno.EIO, errno.EPIPE, errno.ECONNRESET, errno.ENXIO, errno.EBADF})


class AsyncioStream:
    """A ByteStream over an asyncio (StreamReader, StreamWriter) pair."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, name: str = "") -> None:
        self.reader = reader
        self.writer = writer
        self.name = name or str(writer.get_extra_info("peername"))
        self._closed = False

    def __repr__(self) -> str:
        return f"<AsyncioStream {self.name}>"

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes:
        if self._closed:
            raise LinkClosed(f"{self.name}: stream closed")
        try:
            async with asyncio.timeout(timeout):
                data = await self.reader.read(n)
        except TimeoutError:
            raise LinkTimeout(f"{self.name}: no data within {timeout} s") from None
        except (ConnectionError, OSError) as exc:
            raise LinkClosed(f"{self.name}: {exc}") from exc
        if not data:
            raise LinkClosed(f"{self.name}: peer closed the stream")
        return data

    async def write(self, data: bytes) -> None:
        if self._closed or self.writer.is_closing():
            raise LinkClosed(f"{self.name}: stream closed")
        try:
            self.writer.write(data)
            await self.writer.drain()
        except (ConnectionError, OSError) as exc:
            raise LinkClosed(f"{self.name}: {exc}") from exc

    async def aclose(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        try:
            async with asyncio.timeout(1.0):
                await self.writer.wait_closed()
        except (TimeoutError, ConnectionError, OSError):
            self.writer.transport.abort()


class FdStream:
    """A ByteStream over a non-blocking file descriptor (serial port, pty, char device).

    ``closer`` releases the descriptor (e.g. pyserial's ``close``); default ``os.close``.
    EOF and EIO (a pty whose other side closed) read as ``LinkClosed``.
    """

    def __init__(self, fd: int, name: str, closer: Callable[[], None] | None = None) -> None:
        os.set_blocking(fd, False)
        self.fd = fd
        self.name = name
        self._closer = closer if closer is not None else (lambda: os.close(fd))
        self._closed = False
        self._waiters: set[asyncio.Future[None]] = set()

    def __repr__(self) -> str:
        return f"<FdStream {self.name}{' closed' if self._closed else ''}>"

    async def _ready(self, writable: bool) -> None:
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()

        def wake() -> None:
            if not fut.done():
                fut.set_result(None)

        (loop.add_writer if writable else loop.add_reader)(self.fd, wake)
        self._waiters.add(fut)
        try:
            await fut
        finally:
            self._waiters.discard(fut)
            if not self._closed:
                (loop.remove_writer if writable else loop.remove_reader)(self.fd)

    def _gone(self, exc: OSError) -> LinkError:
        if exc.errno in _GONE:
            return LinkClosed(f"{self.name}: other end closed ({exc.strerror})")
        return LinkError(f"{self.name}: {exc}")

    async def read(self, n: int = 4096, timeout: float | None = None) -> bytes:
        try:
            async with asyncio.timeout(timeout):
                while True:
                    if self._closed:
                        raise LinkClosed(f"{self.name}: stream closed")
                    try:
                        data = os.read(self.fd, n)
                    except BlockingIOError:
                        await self._ready(writable=False)
                        continue
                    except OSError as exc:
                        raise self._gone(exc) from exc
                    if not data:
                        raise LinkClosed(f"{self.name}: end of stream")
                    return data
        except TimeoutError:
            raise LinkTimeout(f"{self.name}: no data within {timeout} s") from None

    async def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            if self._closed:
                raise LinkClosed(f"{self.name}: stream closed")
            try:
                sent = os.write(self.fd, view)
            except BlockingIOError:
                await self._ready(writable=True)
                continue
            except OSError as exc:
                raise self._gone(exc) from exc
            view = view[sent:]

    async def aclose(self) -> None:
        if self._closed:
            return
        self._closed = True
        loop = asyncio.get_running_loop()
        loop.remove_reader(self.fd)
        loop.remove_writer(self.fd)
        for fut in self._waiters:  # a pending read/write wakes, sees _closed: LinkClosed
            if not fut.done():
                fut.set_result(None)
        with contextlib.suppress(OSError):
            self._closer()


class PtyStream(FdStream):
    """The master side of a pty made by :func:`open_pty`.

    It holds the slave open itself, so -- like a device on a serial line -- it never sees
    the host "leave": a host may close and reopen ``slave_path`` at will. (Without that,
    reading the master gives EIO whenever no slave is open, even before the first open.)
    """

    def __init__(self, master: int, slave: int, slave_path: str, link_path: pathlib.Path | None) -> None:
        super().__init__(master, f"pty {link_path or slave_path}", self._release)
        self.slave_path = slave_path
        self.link_path = link_path
        self._slave = slave

    def _release(self) -> None:
        os.close(self.fd)
        os.close(self._slave)
        if self.link_path is not None and self.link_path.is_symlink():
            with contextlib.suppress(OSError):
                if os.readlink(self.link_path) == self.slave_path:
                    self.link_path.unlink()


def open_pty(link_path: str | os.PathLike[str] | None = None) -> tuple[PtyStream, str]:
    """A new pty: (master side as a ByteStream, slave path). The slave is raw (no echo, no
    line editing, no CR/LF translation). With ``link_path`` a symlink to the slave is made
    there (replacing a stale symlink, never another file) and removed on ``aclose``.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    slave_path = os.ttyname(slave)
    link = None if link_path is None else pathlib.Path(link_path)
    try:
        if link is not None:
            if link.is_symlink():
                link.unlink()
            os.symlink(slave_path, link)
    except OSError as exc:
        os.close(master)
        os.close(slave)
        raise LinkError(f"cannot link pty {slave_path} at {link}: {exc}") from exc
    return PtyStream(master, slave, slave_path, link), slave_path


# --------------------------------------------------------------------------- URLs


def _bad(url: str, expected: str) -> ConfigError:
    return ConfigError(f"stream URL {url!r}: expected {expected}", value=url, expected=expected)


def parse_stream_url(url: str) -> tuple[str, dict[str, object]]:
    """``url`` -> ("tcp", {host, port}) or ("path", {path, baud, rtscts}). Raises ``ConfigError``."""
    if "://" not in url:
        if not url:
            raise _bad(url, "tcp://HOST:PORT, serial://PATH, pty://PATH or a device path")
        return "path", {"path": url, "baud": DEFAULT_BAUD, "rtscts": False}
    parts = urllib.parse.urlsplit(url)
    if parts.scheme == "tcp":
        try:
            host, port = parts.hostname, parts.port
        except ValueError:
            raise _bad(url, "tcp://HOST:PORT with a numeric port") from None
        if not host or port is None or parts.path not in ("", "/") or parts.query:
            raise _bad(url, "tcp://HOST:PORT (e.g. tcp://127.0.0.1:23)")
        return "tcp", {"host": host, "port": port}
    if parts.scheme == "pty" and not parts.netloc and parts.path and not parts.query:
        return "path", {"path": parts.path, "baud": DEFAULT_BAUD, "rtscts": False}  # pty:///tmp/galil
    if parts.scheme == "serial":
        query = dict(urllib.parse.parse_qsl(parts.query))
        baud_text, rtscts = query.pop("baud", str(DEFAULT_BAUD)), query.pop("rtscts", "0")
        if parts.netloc or not parts.path or query or not baud_text.isdigit() or rtscts not in ("0", "1"):
            raise _bad(url, "serial:///DEVICE[?baud=N&rtscts=0|1] (e.g. serial:///dev/ttyUSB0?baud=115200)")
        return "path", {"path": parts.path, "baud": int(baud_text), "rtscts": rtscts == "1"}
    raise _bad(url, "tcp://HOST:PORT, serial://PATH, pty://PATH or a device path")


async def open_stream(url: str, *, timeout: float = 5.0) -> AsyncioStream | FdStream:
    """Open the byte stream at ``url`` (see module docstring)."""
    kind, args = parse_stream_url(url)
    if kind == "tcp":
        try:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection(str(args["host"]), int(str(args["port"]))), timeout)
        except (OSError, TimeoutError) as exc:
            raise LinkError(f"{url}: cannot connect: {exc or 'timed out'}") from exc
        return AsyncioStream(reader, writer, url)
    return _open_path(url, str(args["path"]), int(str(args["baud"])), bool(args["rtscts"]))


def _open_path(url: str, path: str, baud: int, rtscts: bool) -> FdStream:
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as exc:
        raise LinkError(f"{url}: cannot open: {exc}") from exc
    if not os.isatty(fd):
        return FdStream(fd, url)  # e.g. /dev/galilpci0: no line settings to make
    os.close(fd)
    try:
        port = serial.Serial(path, baudrate=baud, rtscts=rtscts, timeout=None)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise LinkError(f"{url}: cannot open serial port: {exc}") from exc
    try:
        # pyserial leaves VMIN=0/VTIME=0, where an empty read returns b"" (looks like EOF);
        # VMIN=1 makes an empty non-blocking read EAGAIN, so b"" really means hang-up.
        attrs = termios.tcgetattr(port.fileno())
        attrs[6][termios.VMIN], attrs[6][termios.VTIME] = 1, 0
        termios.tcsetattr(port.fileno(), termios.TCSANOW, attrs)
    except termios.error as exc:
        port.close()
        raise LinkError(f"{url}: cannot configure serial port: {exc}") from exc
    return FdStream(port.fileno(), url, port.close)


# --------------------------------------------------------------------------- server

Handler = Callable[[AsyncioStream], Awaitable[None]]


class StreamServer:
    """Serve each TCP connection on ``host:port`` (127.0.0.1, ephemeral by default) to
    ``handler(stream)``. ``LinkClosed`` from a handler is a normal end; other errors are
    logged and end that connection only. ``aclose`` stops listening and ends every
    connection."""

    def __init__(self, handler: Handler, host: str = "127.0.0.1", port: int = 0) -> None:
        self.handler = handler
        self.host = host
        self._port = port
        self._server: asyncio.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self._closing = False

    @property
    def port(self) -> int:
        return self._port

    @property
    def url(self) -> str:
        return f"tcp://{self.host}:{self._port}"

    async def start(self) -> None:
        try:
            self._server = await asyncio.start_server(self._on_client, self.host, self._port)
        except OSError as exc:
            raise LinkError(f"cannot listen on {self.host}:{self._port}: {exc}") from exc
        self._port = self._server.sockets[0].getsockname()[1]

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._tasks.add(task)
        stream = AsyncioStream(reader, writer)
        try:
            await self.handler(stream)
        except LinkClosed:
            pass
        except asyncio.CancelledError:
            if not self._closing:
                raise
        except Exception:
            log.exception("stream handler for %s failed", stream.name)
        finally:
            self._tasks.discard(task)
            await stream.aclose()

    async def aclose(self) -> None:
        self._closing = True
        if self._server is not None:
            self._server.close()
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        if self._server is not None:
            await self._server.wait_closed()

    async def __aenter__(self) -> StreamServer:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()
