"""The shell: runs command lines of one session, reports errors, counts failures.

The same :class:`Shell` serves the interactive console and ``--script``: a bad line prints
one clear error line and the session goes on; the shell counts it, and the script runner
turns the count into the exit status. Only a closed link ends a session early, since no
later command could succeed.
"""

from __future__ import annotations

import asyncio
import sys
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from wamcell.errors import LinkClosed, WamcellError
from wamcell.repl.language import Command, CommandError, CommandTable, Param


@dataclass(frozen=True, slots=True)
class Output:
    """Where a session writes: ``line`` for answers and live traffic, ``error`` for failures.

    In the console both go through prompt_toolkit's patched stdout, so output arriving while
    the user types is printed above the prompt instead of through it.
    """

    line: Callable[[str], None]
    error: Callable[[str], None]


def stdio_output() -> Output:
    """Answers to stdout, errors to stderr, both flushed at once (keeps the order readable)."""

    def line(text: str) -> None:
        print(text, flush=True)

    def error(text: str) -> None:
        sys.stdout.flush()
        print(text, file=sys.stderr, flush=True)

    return Output(line, error)


class Session(Protocol):
    """One attachment (a CAN bus or a Galil) as the shell sees it."""

    #: prompt text, e.g. ``"can> "``
    prompt: str
    #: the session's own commands (the shell adds help, quit, sleep, echo)
    table: CommandTable

    def words(self, kind: str, typed: Sequence[str]) -> Iterable[str]:
        """Completion words for a parameter of ``kind`` (see :func:`language.complete`)."""
        ...

    async def aclose(self) -> None:
        """Stop background tasks and close the link."""
        ...


@dataclass
class Shell:
    """Runs lines against a session's table plus the common commands."""

    session: Session
    out: Output
    failures: int = 0
    commands_run: int = 0
    finished: bool = False
    #: the link closed under the session (the console then exits with status 1)
    link_lost: bool = False
    _current: asyncio.Task[None] | None = field(default=None, repr=False)
    _interrupting: bool = field(default=False, repr=False)

    def __post_init__(self) -> None:
        table = self.session.table
        table.add(Command("help", (Param("COMMAND", "command", optional=True),),
                          "list the commands, or explain one", self._help, aliases=("?",)))
        table.add(Command("quit", (), "leave the console", self._quit, aliases=("exit",)))
        table.add(Command("sleep", (Param("MS"),), "wait MS milliseconds (scripts)", self._sleep))
        table.add(Command("echo", (Param("TEXT", optional=True, repeat=True),),
                          "print TEXT (labels script output)", self._echo))

    async def run_line(self, line: str, where: str = "") -> bool:
        """Run one line; on failure print ``[where: ]line: message`` and return False."""
        if self.finished:
            return False
        self.commands_run += 1
        task = asyncio.ensure_future(self.session.table.execute(line))
        self._current = task
        prefix = f"{where}: " if where else ""
        try:
            await task
            return True
        except asyncio.CancelledError:
            if not self._interrupting:  # the whole session is being cancelled
                raise
            self._interrupting = False
            self.out.error(f"{prefix}{line.strip()}: interrupted")
        except LinkClosed as exc:
            self.out.error(f"{prefix}{line.strip()}: link closed: {exc}; ending the session")
            self.finished = True
            self.link_lost = True
        except WamcellError as exc:
            self.out.error(f"{prefix}{line.strip()}: {exc}")
        except Exception as exc:  # a bug must not kill an interactive console: report it
            detail = "".join(traceback.format_exception_only(exc)).strip()
            self.out.error(f"{prefix}{line.strip()}: internal error: {detail}")
            traceback.print_exc(file=sys.stderr)
        finally:
            self._current = None
        self.failures += 1
        return False

    def interrupt(self) -> bool:
        """Cancel the running command (Ctrl-C while it runs); False if none runs."""
        if self._current is None or self._current.done():
            return False
        self._interrupting = True
        self._current.cancel()
        return True

    async def _help(self, args: list[str]) -> None:
        self.out.line(self.session.table.help_text(args[0] if args else None))

    async def _quit(self, args: list[str]) -> None:
        self.finished = True

    async def _sleep(self, args: list[str]) -> None:
        try:
            ms = float(args[0])
        except ValueError:
            raise CommandError(f"sleep: {args[0]!r} is not a number of milliseconds") from None
        if not 0 <= ms <= 3_600_000:
            raise CommandError(f"sleep: {ms} ms is outside 0..3600000")
        await asyncio.sleep(ms / 1000)

    async def _echo(self, args: list[str]) -> None:
        self.out.line(" ".join(args))
