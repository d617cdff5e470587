"""The interactive console (prompt_toolkit) and the ``--script`` runner over one :class:`Shell`.

Console: input history in a file (up-arrow, Ctrl-R), Tab completion of commands and of
their arguments (property names for the node being addressed, node ids, choices), and
``patch_stdout`` so that live traffic printed by background tasks appears above the prompt
and never through the line being typed. Ctrl-C clears the line at the prompt and cancels a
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
from collections.abc import Iterable, Iterator
from pathlib import Path

from prompt_toolkit import PromptSession
from prompt_toolkit.completion import CompleteEvent, Completer, Completion
from prompt_toolkit.document import Document
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from prompt_toolkit.patch_stdout import patch_stdout

from wamcell.repl.language import complete, is_comment
from wamcell.repl.shell import Shell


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


def open_history(path: Path | None) -> History:
    """File history at ``path`` (its folder is created), or in memory when ``None``."""
    if path is None:
        return InMemoryHistory()
    path.parent.mkdir(parents=True, exist_ok=True)
    return FileHistory(str(path))


async def run_console(shell: Shell, history: History) -> int:
    """Prompt, run, repeat until ``quit``/Ctrl-D or a closed link. Returns the exit status."""
    prompt: PromptSession[str] = PromptSession(
        history=history, completer=TableCompleter(shell), complete_while_typing=False
    )
    loop = asyncio.get_running_loop()
    with patch_stdout(raw=True), _sigint_cancels(loop, shell):
        while not shell.finished:
            try:
                line = await prompt.prompt_async(shell.session.prompt)
            except KeyboardInterrupt:
                continue
            except EOFError:
                break
            if not is_comment(line):
                await shell.run_line(line)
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
