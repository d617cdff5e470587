"""The program: ready line, TCP + pty + control port, clean stop on SIGTERM and SIGINT."""

from __future__ import annotations

import asyncio
import signal
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration


async def _start(*args: str) -> tuple[asyncio.subprocess.Process, dict[str, str]]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "emulators.galil1816", *args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    )
    assert proc.stdout is not None
    line = (await asyncio.wait_for(proc.stdout.readline(), 20)).decode()
    assert line.startswith("galil1816 ready"), line
    fields = dict(w.split("=", 1) for w in line.split()[2:])
    return proc, fields


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
async def test_program_serves_and_stops_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    link = tmp_path / "galil"
    proc, fields = await _start("--listen", "tcp://127.0.0.1:0", "--pty", str(link),
                                "--control", "tcp://127.0.0.1:0", "--set", "emulator.serial=42")
    try:
        host, port = fields["listen"].removeprefix("tcp://").split(":")
        reader, writer = await asyncio.open_connection(host, int(port))
        writer.write(b"\x12\x16\rMG _BN\r")
        assert await asyncio.wait_for(reader.readexactly(30), 5) == b"DMC1816 Rev 1.1a\r\n: 42.0000\r\n:"
        chost, cport = fields["control"].removeprefix("tcp://").split(":")
        creader, cwriter = await asyncio.open_connection(chost, int(cport))
        cwriter.write(b"fault amplifier on\n")
        assert await asyncio.wait_for(creader.readline(), 5) == b"ok\n"
        assert link.is_symlink() and fields["pty"] == str(link.resolve())
        writer.close()
        cwriter.close()
    finally:
        proc.send_signal(sig)
        rc = await asyncio.wait_for(proc.wait(), 10)
    assert rc == 0
    assert not link.exists()


async def test_bad_arguments_exit_2() -> None:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "emulators.galil1816", "--listen", "udp://x", stderr=asyncio.subprocess.PIPE)
    _, err = await asyncio.wait_for(proc.communicate(), 20)
    assert proc.returncode == 2 and b"tcp://HOST:PORT" in err
