"""The interactive console (prompt_toolkit) and the ``--script`` runner over one :class:`Shell`.

Console: input history in a file (up-arrow, Ctrl-R), Tab completion of commands and of
their arguments (property names for the node being addressed, node ids, choices), and
:class:`ConsoleOutput`, so that live traffic printed by background tasks appears above the
prompt and never through the line being typed. Ctrl-C clears the line at the prompt and cancels a
command that is running; Ctrl-D or ``quit`` leaves.

Script: the same lines without a terminal. Each command is echoed as ``> line`` before its
answers; comments and blank lines are skipped. A failing line prints one error line naming
``FILE:LINE`` and the script continues. Exit status: 0 when every command succeeded, 1 when
any failed (or the link closed), see :func:`run_script`.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TextIO

from prompt_toolkit import PromptSession
from prompt_toolkit.application import run_in_terminal
from prompt_toolkit.completion import CompleteEvent, Completer, Completion
from prompt_toolkit.document import Document
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from prompt_toolkit.patch_stdout import patch_stdout

from wamcell.repl.language import complete, is_comment
from wamcell.repl.shell import Output, Shell


class TableCompleter(Completer):
    """prompt_toolkit adapter around the pure :func:`wamcell.repl.language.complete`."""

    def __init__(self, shell: Shell) -> None:
        self._shell = shell

    def get_completions(self, document: Document, complete_event: CompleteEvent) -> Iterator[Completion]:
        before = document.text_before_cursor
        word = document.get_word_before_cursor(WORD=True)
        session = self._shell.session
        for candidate in complete(session.table, before, session.words):
            yield Completion(candidate, start_position=-len(word))


class ConsoleOutput:
    """Where the console's lines go, so that they never garble the prompt.

    While a command runs there is no prompt: lines are written straight to the terminal,
    in order. While the prompt is up (live traffic arriving as the user types), lines are
    collected for ``interval`` s and printed above the prompt in one go with prompt_toolkit's
    ``run_in_terminal``, which hides the prompt, prints, and draws it again with the text
    being typed intact. :meth:`drain` empties the buffer before each prompt is shown.
    """

    def __init__(self, stream: TextIO | None = None, interval: float = 0.05) -> None:
        self._stream = stream if stream is not None else sys.__stdout__
        self.interval = interval
        self.prompting: Callable[[], bool] = lambda: False
        self._pending: list[str] = []
        self._handle: asyncio.TimerHandle | None = None
        self._printing: set[asyncio.Future[None]] = set()

    def output(self) -> Output:
        return Output(self._push, self._push)

    def _push(self, text: str) -> None:
        self._pending.append(text)
        if not self.prompting():
            self.drain()
        elif self._handle is None:
            self._handle = asyncio.get_running_loop().call_later(self.interval, self._above_prompt)

    def _above_prompt(self) -> None:
        self._handle = None
        text = self._take()
        if text and self.prompting():
            fut = asyncio.ensure_future(run_in_terminal(lambda: self._write(text)))
            self._printing.add(fut)
            fut.add_done_callback(self._printing.discard)
        elif text:
            self._write(text)

    def drain(self) -> None:
        """Write what is pending now (no prompt is being shown)."""
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None
        text = self._take()
        if text:
            self._write(text)

    def _take(self) -> str:
        text = "".join(f"{t}\n" for t in self._pending)
        self._pending.clear()
        return text

    def _write(self, text: str) -> None:
        if self._stream is not None:
            self._stream.write(text)
            self._stream.flush()


def open_history(path: Path | None) -> History:
    """File history at ``path`` (its folder is created), or in memory when ``None``."""
    if path is None:
        return InMemoryHistory()
    path.parent.mkdir(parents=True, exist_ok=True)
    return FileHistory(str(path))


async def run_console(shell: Shell, history: History, console: ConsoleOutput | None = None) -> int:
    """Prompt, run, repeat until ``quit``/Ctrl-D or a closed link. Returns the exit status.

    ``console`` is the output the session writes to (it learns when the prompt is up); stray
    writes to stdout by other code are kept off the prompt by ``patch_stdout``.
    """
    prompt: PromptSession[str] = PromptSession(
        history=history, completer=TableCompleter(shell), complete_while_typing=False
    )
    if console is not None:
        console.prompting = lambda: prompt.app.is_running
    loop = asyncio.get_running_loop()
    with patch_stdout(raw=True), _sigint_cancels(loop, shell):
        while not shell.finished:
            if console is not None:
                console.drain()
            try:
                line = await prompt.prompt_async(shell.session.prompt)
            except KeyboardInterrupt:
                continue
            except EOFError:
                break
            if not is_comment(line):
                await shell.run_line(line)
    if console is not None:
        console.drain()
    return 1 if shell.link_lost else 0


@contextlib.contextmanager
def _sigint_cancels(loop: asyncio.AbstractEventLoop, shell: Shell) -> Iterator[None]:
    """While a command runs the terminal is cooked, so Ctrl-C is SIGINT: cancel the command."""
    try:
        loop.add_signal_handler(signal.SIGINT, shell.interrupt)
    except (NotImplementedError, RuntimeError):  # not the main thread / no signals here
        yield
        return
    try:
        yield
    finally:
        loop.remove_signal_handler(signal.SIGINT)


async def run_script(shell: Shell, lines: Iterable[str], name: str) -> int:
    """Run ``lines`` in order, echoing each; 0 if all succeeded, 1 if any failed."""
    for number, raw in enumerate(lines, start=1):
        line = raw.rstrip("\r\n")
        if is_comment(line):
            continue
        shell.out.line(f"> {line.strip()}")
        await shell.run_line(line, where=f"{name}:{number}")
        if shell.finished:
            break
    if shell.failures:
        shell.out.error(f"{name}: {shell.failures} of {shell.commands_run} command(s) failed")
        return 1
    return 0
