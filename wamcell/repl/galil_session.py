"""The Galil console: the thesis's teach pendant (A.3) as a terminal.

Anything that is not a console command is DMC text and goes to the controller as one line
(``;`` separates commands, exactly as on the wire; ``^R^V`` may be typed as the four
characters). The console waits for one reply per command (reference §1.2: ``:``, ``data``
CR LF ``:``, or ``?``), prints each decoded with its delay after the line was sent, and
after any ``?`` asks ``TC1`` and prints the reason -- the line then counts as failed, with
the Galil code in a :class:`~wamcell.errors.DeviceError`. Every line and its replies are kept
in the session history (``history``), like the 'History' list of the thesis's GUI.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from wamcell.errors import DeviceError, LinkTimeout, ProtocolError
from wamcell.links.base import ByteStream
from wamcell.protocols.galil import (
    COMMANDS,
    Data,
    Error,
    Malformed,
    Reply,
    ReplyFramer,
    Unsolicited,
    parse_tc1,
    split_commands,
)
from wamcell.repl.galil_format import explain, mnemonic_of, summary
from wamcell.repl.language import Command, CommandError, CommandTable, Param
from wamcell.repl.shell import Output

#: caret notation people type for the control-character commands (reference §7 #26)
CARETS = {"^R^V": "\x12\x16", "^R^S": "\x12\x13"}


@dataclass(frozen=True, slots=True)
class Exchange:
    """One line of the history: what was sent, each command's reply text, the delay (ms)."""

    line: str
    replies: tuple[str, ...]
    ms: float


@dataclass
class GalilSession:
    """One console on one DMC byte stream (TCP, serial, pty)."""

    stream: ByteStream
    out: Output
    timeout: float = 1.0
    #: skip the controller's echo of each line (serial links with EO1; reference §2.3)
    echo: bool = False
    prompt: str = "dmc> "
    history: list[Exchange] = field(default_factory=list)
    _framer: ReplyFramer = field(default_factory=ReplyFramer)
    _pending: list[Reply] = field(default_factory=list)
    _stale: bool = False
    _syncs: int = 0

    def __post_init__(self) -> None:
        self.table = CommandTable(
            fallback=self._dmc,
            fallback_help="anything else: DMC commands, sent as typed "
                          "(e.g. 'SP 100000;PT 1', 'TPX', 'HM;BG', '^R^V')",
            fallback_words=tuple(sorted(m for m in COMMANDS if m.isalpha())),
        )
        self.table.add(Command("history", (Param("N", optional=True),),
                               "the last N lines sent and their replies (all by default)", self._history))
        self.table.add(Command("timeout", (Param("MS", optional=True),),
                               "show or set the reply timeout", self._timeout))

    def start(self) -> None:
        """Nothing runs in the background: the DMC protocol is strictly request/reply."""

    async def aclose(self) -> None:
        await self.stream.aclose()

    def words(self, kind: str, typed: Sequence[str]) -> Iterable[str]:
        return []

    async def _dmc(self, line: str) -> None:
        text = line
        for caret, chars in CARETS.items():
            text = text.replace(caret, chars)
        commands = split_commands(text)
        replies, ms = await self.exchange(text, len(commands))
        shown = []
        for cmd, reply in zip(commands, replies, strict=True):
            meaning = explain(cmd, reply)
            shown.append(meaning)
            mnemonic = mnemonic_of(cmd)
            hint = "" if mnemonic in ("MG", "=") else summary(mnemonic)
            self.out.line(f"{_printable(cmd).strip() or '(empty)':<16} {meaning:<40} {hint}".rstrip())
        self.out.line(f"{'':<16} ({ms:.2f} ms)")
        failed = [cmd for cmd, reply in zip(commands, replies, strict=True) if isinstance(reply, Error)]
        code, why = (await self._tc1()) if failed else (0, "")
        self.history.append(Exchange(line, tuple(shown) + ((f"TC1: {code} {why}",) if failed else ()), ms))
        if failed:
            self.out.line(f"{'':<16} TC1: {code} {why}")
            raise DeviceError(code, why, device=f"galil ({_printable(failed[0]).strip()})")

    async def exchange(self, text: str, count: int) -> tuple[list[Reply], float]:
        """Send ``text`` + CR; the ``count`` replies and ms from sending to the last one."""
        if self._stale:
            await self._resync()
        data = text.encode("latin-1") + b"\r"
        if self.echo:
            self._framer.expect_echo(data)
        start = time.perf_counter()
        await self.stream.write(data)
        replies: list[Reply] = []
        while len(replies) < count:
            replies.append(await self._next(start))
        return replies, (time.perf_counter() - start) * 1000

    async def _next(self, start: float) -> Reply:
        while not self._pending:
            left = self.timeout - (time.perf_counter() - start)
            try:
                if left <= 0:
                    raise LinkTimeout("timed out")
                chunk = await self.stream.read(4096, timeout=left)
            except LinkTimeout:
                self._stale = True
                ms = self.timeout * 1000
                raise LinkTimeout(f"no reply from the controller within {ms:.0f} ms") from None
            for item in self._framer.feed(chunk):
                if isinstance(item, Unsolicited):
                    self.out.line(f"unsolicited: {item.data.decode('latin-1')!r}")
                elif isinstance(item, Malformed):
                    self.out.line(f"malformed reply dropped: {item.reason}")
                else:
                    self._pending.append(item)
        return self._pending.pop(0)

    async def _tc1(self) -> tuple[int, str]:
        """Ask why (``TC1``, reference §1.5); reading it clears the code."""
        replies, _ = await self.exchange("TC1", 1)
        reply = replies[0]
        if not isinstance(reply, Data):
            raise ProtocolError(f"TC1 answered {'?' if isinstance(reply, Error) else ':'} instead of a code")
        return parse_tc1(reply.text)

    async def _resync(self) -> None:
        """After a timeout, replies to the timed-out line may still come. The controller
        answers in order, so send ``MG "token"`` and drop everything up to its echo."""
        self._syncs += 1
        token = f"REPL SYNC {self._syncs}"
        self._pending.clear()
        self._stale = False
        start = time.perf_counter()
        await self.stream.write(f'MG "{token}"\r'.encode("latin-1"))
        while True:
            reply = await self._next(start)
            if isinstance(reply, Data) and reply.text.strip() == token:
                return

    async def _history(self, args: list[str]) -> None:
        n = len(self.history)
        if args:
            try:
                n = int(args[0])
            except ValueError:
                raise CommandError(f"history: {args[0]!r} is not a number of lines") from None
        entries = self.history[-n:] if n > 0 else []
        first = len(self.history) - len(entries) + 1
        for i, ex in enumerate(entries, start=first):
            self.out.line(f"{i:4}  {_printable(ex.line):<28} {' | '.join(ex.replies):<40} {ex.ms:8.2f} ms")
        if not self.history:
            self.out.line("(no DMC lines sent yet)")

    async def _timeout(self, args: list[str]) -> None:
        if args:
            try:
                ms = float(args[0])
            except ValueError:
                raise CommandError(f"timeout: {args[0]!r} is not a number of milliseconds") from None
            if not 0 < ms <= 60_000:
                raise CommandError(f"timeout: {ms:g} ms is outside (0, 60000]")
            self.timeout = ms / 1000
        self.out.line(f"reply timeout {self.timeout * 1000:g} ms")


def _printable(text: str) -> str:
    """Control characters in caret notation (``^R^V``)."""
    return "".join(f"^{chr(ord(c) + 64)}" if ord(c) < 32 else c for c in text)
