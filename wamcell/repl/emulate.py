"""``--emulate puck|galil``: start one of our emulators on ephemeral loopback ports.

Each emulator prints one ready line naming where it listens; :func:`parse_ready` takes the
``key=value`` words of that line. The console attaches to the data URL and to the control
port. Emulators are child processes (``python -m emulators....``): the core package never
imports them (ARCHITECTURE import rules).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from types import MappingProxyType

from wamcell.errors import LinkError
from wamcell.repl.launch import python_module, start_child


@dataclass(frozen=True, slots=True)
class EmulatorSpec:
    """How to start one emulator and read its ready line."""

    module: str
    args: tuple[str, ...]
    ready_prefix: str
    #: ready-line key of the data URL and of the control URL
    url_key: str
    control_key: str
    #: turns the value under ``url_key`` into the URL the console opens
    url_of: Callable[[str], str] = str


EMULATORS = MappingProxyType({
    "puck": EmulatorSpec(
        "emulators.wam_puck",
        ("--serve", "socketcand://127.0.0.1:0/can0", "--control", "tcp://127.0.0.1:0", "--ft"),
        "wam_puck ready", "serve", "control"),
    "galil": EmulatorSpec(
        "emulators.galil1816",
        ("--listen", "tcp://127.0.0.1:0", "--control", "tcp://127.0.0.1:0"),
        "galil1816 ready", "listen", "control"),
})


@dataclass(frozen=True, slots=True)
class Emulator:
    url: str
    control: str | None
    ready: str


def parse_ready(line: str) -> dict[str, str]:
    """``name ready a=1 b=x`` -> ``{"a": "1", "b": "x"}`` (words without ``=`` skipped)."""
    pairs = (w.partition("=") for w in line.split())
    return {k: v for k, sep, v in pairs if sep}


@asynccontextmanager
async def start_emulator(kind: str, extra: tuple[str, ...] = ()) -> AsyncIterator[Emulator]:
    """Run emulator ``kind`` until the context exits; yields where to attach."""
    spec = EMULATORS[kind]
    child = await start_child(python_module(spec.module, *spec.args, *extra),
                              lambda s: s.startswith(spec.ready_prefix))
    try:
        fields = parse_ready(child.ready)
        if spec.url_key not in fields:
            raise LinkError(f"{spec.module} ready line {child.ready!r} has no {spec.url_key}=")
        yield Emulator(spec.url_of(fields[spec.url_key]), fields.get(spec.control_key), child.ready)
    finally:
        await child.stop()
