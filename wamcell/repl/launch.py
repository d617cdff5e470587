"""Start an emulator as a child process and wait for its ready line.

``wamcell repl --emulate puck|galil`` (and the tests) run ``python -m emulators.<name> ...``
as a subprocess -- the core package never imports the emulators (ARCHITECTURE import rules);
it meets them on the wire. Readiness is the emulator's own ready line on stdout, never a
guessed delay. The child gets its own process group, is stopped with SIGINT (its clean-stop
path), then SIGKILL if it does not exit in time.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from wamcell.errors import LinkError, LinkTimeout


@dataclass
class Child:
    """A running emulator: its process, its parsed ready line and the output it printed."""

    process: asyncio.subprocess.Process
    ready: str
    lines: list[str] = field(default_factory=list)
    _drain: asyncio.Task[None] | None = None

    async def stop(self, grace: float = 5.0) -> int:
        """SIGINT, wait ``grace`` s, then SIGKILL. Returns the exit status."""
        proc = self.process
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGINT)
            try:
                await asyncio.wait_for(proc.wait(), grace)
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                await proc.wait()
        if self._drain is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await self._drain
        assert proc.returncode is not None
        return proc.returncode


async def start_child(
    argv: Sequence[str], is_ready: Callable[[str], bool], timeout: float = 30.0
) -> Child:
    """Run ``argv``; return once a stdout line satisfies ``is_ready``.

    stderr is inherited (the emulator's logs stay visible). Raises :class:`LinkTimeout` when
    no ready line came within ``timeout`` s and :class:`LinkError` when the child exited
    first; the child is stopped in both cases.
    """
    proc = await asyncio.create_subprocess_exec(
        *argv, stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE,
        env=os.environ.copy(), start_new_session=True,
    )
    assert proc.stdout is not None
    lines: list[str] = []

    async def first_ready() -> str:
        assert proc.stdout is not None
        while raw := await proc.stdout.readline():
            line = raw.decode(errors="replace").rstrip("\r\n")
            lines.append(line)
            if is_ready(line):
                return line
        raise LinkError(f"{' '.join(argv)} exited without a ready line; it printed: {lines[-5:]}")

    try:
        ready = await asyncio.wait_for(first_ready(), timeout)
    except BaseException as exc:
        await Child(proc, "", lines).stop(grace=2.0)
        if isinstance(exc, TimeoutError):
            raise LinkTimeout(f"{' '.join(argv)}: no ready line within {timeout} s") from None
        raise
    child = Child(proc, ready, lines)
    child._drain = asyncio.get_running_loop().create_task(_drain(proc, lines))
    return child


async def _drain(proc: asyncio.subprocess.Process, lines: list[str]) -> None:
    """Keep reading the child's stdout so it never blocks on a full pipe."""
    assert proc.stdout is not None
    while raw := await proc.stdout.readline():
        lines.append(raw.decode(errors="replace").rstrip("\r\n"))
        del lines[:-200]


def python_module(module: str, *args: str) -> list[str]:
    """``[sys.executable, "-m", module, *args]``: children inherit this interpreter."""
    return [sys.executable, "-m", module, *args]
