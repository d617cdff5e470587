"""The host-side rail driver: one RTU's Galil over any byte stream (thesis 3.2, A.1.2, A.3).

:class:`RailDriver` speaks the DMC language through the shared codec. What it does:

* ``connect``: open the stream (``open_stream(url)``: TCP, serial/pty, ``/dev/galilpci0``,
  or a test's in-memory pair), turn echo off on serial links (``EO0``; the echo of that one
  line is skipped), identify with ``^R^V``, and configure (SP, AC, DC and ``extra``).
* ``initialise``: thesis A.3 -- slow speed, ``HM;BG``, wait for ``_BGA`` = 0 and SC 10,
  ``SP 100000``, ``PT 1``, ``PA 314500``, wait until there.
* ``cycle`` / ``exchange``: the per-cycle ``TPX;PA n`` in one line (A.1.2); the reply must
  be ``data\\r\\n:`` then ``:`` ("both commands accepted"); returns the encoder position.
* Errors: a ``?`` is followed by ``TC1`` and raised as :class:`DeviceError` (code, text); a
  reply that breaks the protocol is a :class:`ProtocolError`; both stop the sled (``ST``,
  best effort) before they propagate. A reply that does not come in time raises
  :class:`LinkTimeout`; its late bytes are discarded when they arrive (the driver counts the
  replies it is owed), and after ``max_timeouts`` consecutive timeouts the driver reconnects
  (as EPICS does, ref §2.5) and stops the sled on the new connection. A closed link reconnects
  at once. After any stop, the next ``cycle`` re-enters PT mode first.

The force-to-position conversion (3.5) is the controller's (``controller``), not this driver's.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
from collections.abc import Awaitable, Callable, Sequence
from typing import TYPE_CHECKING

from daemons.rail.config import RailConfig
from wamcell.clock import Clock, RealClock
from wamcell.errors import ControlError, DeviceError, LinkClosed, LinkError, LinkTimeout, ProtocolError
from wamcell.links.base import ByteStream
from wamcell.protocols.galil import (
    COMMANDS,
    SC_TEXT,
    Command,
    Control,
    Data,
    Error,
    FieldCommand,
    Malformed,
    MaskCommand,
    Message,
    Reply,
    ReplyFramer,
    StopCode,
    Unsolicited,
    Value,
    coerce,
    encode_line,
    parse_command,
    parse_numbers,
    parse_tc1,
)
from wamcell.protocols.galil.expr import Num, Operand

Opener = Callable[[], Awaitable[ByteStream]]

TELL_POSITION = MaskCommand("TP", "A")
TC1 = FieldCommand("TC", (Num(1),))
STOP = MaskCommand("ST")
BG_FLAG = Message((Value(Operand("BG", "A")),))
PA_FIELD = COMMANDS["PA"].fields[0]


def _set(mnemonic: str, value: float) -> FieldCommand:
    return FieldCommand(mnemonic, (Num(float(value)),))


@functools.lru_cache(maxsize=4096)
def _cycle_line(target: int) -> tuple[tuple[Command, Command], bytes]:
    """The cycle's ``TPX;PA n`` (A.1.2) for an integer target (counts): its commands and the
    line the codec encodes them to. A pure function of the target, memoised: the sled comes
    back to the same targets (the insertion's two rails repeat about 4 in 5), and each hit
    builds no command and encodes nothing."""
    commands = (TELL_POSITION, _set("PA", target))
    return commands, encode_line(commands, xyzw=True)


@functools.lru_cache(maxsize=4096)
def _position(text: str) -> int:
    """The encoder count (counts) a ``TPX`` reply's text gives: ``int(parse_numbers(text)[0])``,
    memoised, as a standing sled answers the same text every cycle. A text that does not
    parse raises each time, as before (errors are not cached)."""
    return int(parse_numbers(text)[0])


class RailDriver:
    """One rail. Not safe for concurrent use: one request is on the wire at a time."""

    def __init__(self, config: RailConfig, *, clock: Clock | None = None, opener: Opener | None = None,
                 log: logging.Logger | None = None) -> None:
        self.config = config
        self.clock = clock or RealClock(spin_s=0.0)
        self._opener = opener
        self.log = log or logging.getLogger(f"wamcell.rail.{config.name}")
        self.stream: ByteStream | None = None
        self.revision = ""
        self.framer = ReplyFramer()
        self.tracking = False  # PT 1 is known to be on
        self.consecutive_timeouts = 0
        self.reconnects = 0
        self._owed = 0  # replies of timed-out requests still to come (discarded)
        self._echo = False
        self._lock = asyncio.Lock()

    # ------------------------------------------------------------------ connection
    async def _open(self) -> ByteStream:
        if self._opener is not None:
            return await self._opener()
        from wamcell.links.stream import open_stream

        return await open_stream(self.config.url, timeout=self.config.command_timeout_s)

    async def connect(self) -> str:
        """Open, echo off (serial), identify, configure. Returns the revision string."""
        self.stream = await self._open()
        self.framer = ReplyFramer()
        self._owed = 0
        self.consecutive_timeouts = 0
        self.tracking = False
        # a serial link echoes with EO1 (the power-up default) until EO0 has been received
        self._echo = bool(self.config.serial and self.config.echo_expected)
        if self.config.serial:
            await self.request([_set("EO", 0)])
            self._echo = False
        (rev,) = await self.request([Control("^R^V")])
        self.revision = rev.text.strip() if isinstance(rev, Data) else ""
        if not self.revision.startswith(self.config.expect_model):
            raise DeviceError(0, f"expected a {self.config.expect_model}, found {self.revision!r}",
                              device=self.config.name)
        await self.request(self._configuration())
        self.log.info("%s: connected to %s (%s)", self.config.name, self.config.url, self.revision)
        return self.revision

    def _configuration(self) -> list[Command]:
        c = self.config
        cmds: list[Command] = [_set("SP", c.speed), _set("AC", c.accel), _set("DC", c.decel)]
        return cmds + [parse_command(text) for text in c.extra]

    async def reconnect(self) -> None:
        """Close and reopen (``reconnect_attempts`` tries, ``reconnect_delay_s`` apart), then
        stop the sled on the new connection."""
        await self._drop()
        last: Exception | None = None
        for attempt in range(1, self.config.reconnect_attempts + 1):
            try:
                await self.connect()
                self.reconnects += 1
                await self.safe_stop()
                return
            except (LinkError, ProtocolError) as exc:
                last = exc
                self.log.warning("%s: reconnect %d failed: %s", self.config.name, attempt, exc)
                await self._drop()
                await asyncio.sleep(self.config.reconnect_delay_s)
        raise LinkError(f"{self.config.name}: cannot reconnect to {self.config.url}: {last}") from last

    async def _drop(self) -> None:
        stream, self.stream = self.stream, None
        if stream is not None:
            with contextlib.suppress(LinkError):
                await stream.aclose()

    async def aclose(self) -> None:
        await self._drop()

    # ------------------------------------------------------------------ requests
    async def request(self, commands: Sequence[Command], *, timeout: float | None = None,
                      line: bytes | None = None) -> list[Reply]:
        """Send one line; return its replies; ``?`` -> TC1 -> :class:`DeviceError`. ``line`` is
        the commands already encoded (the codec's bytes for them), if the caller has it."""
        async with self._lock:
            replies = await self._exchange(commands, timeout, line)
            if any(isinstance(r, Error) for r in replies):
                (tc,) = await self._exchange([TC1], timeout)
                if not isinstance(tc, Data):
                    raise ProtocolError(f"{self.config.name}: TC1 answered {tc!r}")
                code, text = parse_tc1(tc.text)
                raise DeviceError(code, text, device=self.config.name)
            return replies

    async def _exchange(self, commands: Sequence[Command], timeout: float | None,
                        line: bytes | None = None) -> list[Reply]:
        if self.stream is None:
            raise LinkClosed(f"{self.config.name}: not connected")
        if line is None:
            line = encode_line(list(commands), xyzw=True)
        if self._echo:
            self.framer.expect_echo(line)
        wait = self.config.command_timeout_s if timeout is None else timeout
        replies: list[Reply] = []
        try:
            await self.stream.write(line)
            async with asyncio.timeout(wait):
                while len(replies) < len(commands):
                    for item in self.framer.feed(await self.stream.read(4096)):
                        self._take(item, replies)
        except TimeoutError:
            self._owed += len(commands) - len(replies)
            self.consecutive_timeouts += 1
            raise LinkTimeout(f"{self.config.name}: no reply to {line!r} within {wait} s") from None
        self.consecutive_timeouts = 0
        return replies

    def _take(self, item: object, replies: list[Reply]) -> None:
        if isinstance(item, Unsolicited):
            self.log.info("%s: unsolicited %r", self.config.name, item.data)
        elif isinstance(item, Malformed):
            raise ProtocolError(f"{self.config.name}: {item.reason}: {item.data[:40]!r}")
        elif self._owed:
            self._owed -= 1  # the late reply of a timed-out request
        else:
            replies.append(item)  # type: ignore[arg-type]

    async def command(self, text: str, *, timeout: float | None = None) -> str:
        """One command as text (e.g. ``"SP ?"``); its data ('' for ``:``). For people and tools."""
        (reply,) = await self.request([parse_command(text)], timeout=timeout)
        return reply.text if isinstance(reply, Data) else ""

    async def number(self, text: str) -> float:
        return parse_numbers(await self.command(text))[0]

    # ------------------------------------------------------------------ motion
    async def safe_stop(self) -> None:
        """``ST`` (decelerate at DC, leave PT mode); best effort, never raises."""
        self.tracking = False
        try:
            await self.request([STOP], timeout=self.config.command_timeout_s)
        except (LinkError, ProtocolError, DeviceError) as exc:
            self.log.warning("%s: stop failed: %s", self.config.name, exc)

    stop = safe_stop  # the arm daemon's Rail port

    async def wait_motion_done(self, timeout_s: float) -> None:
        """Poll ``MG _BGA`` until the profile is complete (ref §3.3: the way gclib waits)."""
        deadline = self.clock.now() + timeout_s
        while True:
            (flag,) = await self.request([BG_FLAG])
            if isinstance(flag, Data) and parse_numbers(flag.text)[0] == 0:
                return
            if self.clock.now() > deadline:
                raise LinkTimeout(f"{self.config.name}: motion not done within {timeout_s} s")
            await asyncio.sleep(self.config.poll_s)

    async def initialise(self) -> None:
        """Thesis A.3: home at low speed, then PT mode at the initial position."""
        c = self.config
        # A.3 writes "HM 2000;" for "the RTU speeds are set low". HM takes an axis mask, not
        # a speed (ref §4.1): the slow speed is SP, which HM's first stage uses, and A.3 then
        # "returns" the speed with SP 100000 -- so the thesis means SP 2000 here.
        await self.request([_set("SP", c.home_speed), _set("HV", c.home_hv)])
        await self.request([MaskCommand("HM"), MaskCommand("BG")])
        await self.wait_motion_done(c.home_timeout_s)
        sc = int(await self.number("SC"))
        if sc != StopCode.HOMED:
            raise DeviceError(sc, f"homing ended with SC {sc}: {SC_TEXT.get(sc, '?')}", device=c.name)
        await self.request([_set("SP", c.speed), _set("PT", 1), _set("PA", c.initial_pa)])
        self.tracking = True
        await self.wait_motion_done(c.move_timeout_s)

    async def start(self) -> None:
        """The arm daemon's Rail port: connect, identify, configure, initialise (A.3)."""
        if self.stream is None:
            await self.connect()
        await self.initialise()

    async def cycle(self, target_counts: int) -> int:
        """``TPX;PA n`` (A.1.2): the encoder position now, and the new PT target. Raises
        LinkTimeout (the caller decides whether to ride through), DeviceError, ProtocolError."""
        target = int(coerce(PA_FIELD, target_counts))
        try:
            if not self.tracking:
                await self._enter_tracking()
            commands, line = _cycle_line(target)
            replies = await self.request(commands, timeout=self.config.cycle_timeout_s, line=line)
            if not isinstance(replies[0], Data) or isinstance(replies[1], Data):
                raise ProtocolError(f"{self.config.name}: TPX;PA answered {replies!r}")
            return _position(replies[0].text)
        except LinkTimeout:
            if self.consecutive_timeouts >= self.config.max_timeouts:
                self.log.warning("%s: %d timeouts in a row: reconnecting", self.config.name,
                                 self.consecutive_timeouts)
                await self.reconnect()
            raise
        except LinkClosed:
            await self.reconnect()
            raise
        except (DeviceError, ProtocolError):
            await self.safe_stop()
            raise

    async def _enter_tracking(self) -> None:
        await self.wait_motion_done(self.config.move_timeout_s)  # a stop may still be braking
        await self.request([_set("PT", 1)])
        self.tracking = True

    async def exchange(self, target_m: float) -> float:
        """The arm daemon's Rail port: :meth:`cycle` in metres from home (A.1.2: 167,954 counts/m)."""
        if not math.isfinite(target_m):
            raise ControlError(f"{self.config.name}: rail target {target_m} m is not finite")
        cpm = self.config.counts_per_m
        return await self.cycle(round(target_m * cpm)) / cpm


if TYPE_CHECKING:  # the driver is the arm daemon's Rail port (checked by mypy, no import at run time)
    from daemons.arm.ports import Rail

    def _rail_port(driver: RailDriver) -> Rail:
        return driver
