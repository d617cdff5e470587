"""sd_notify against a real unix datagram socket; the shipped unit files pass systemd-analyze."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from daemons.systemd import Notifier, watchdog_period

UNITS = Path(__file__).resolve().parents[2] / "daemons" / "systemd"


@pytest.fixture
def listener(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = str(tmp_path / "notify")
    sock.bind(path)
    sock.settimeout(5)
    yield sock, path
    sock.close()


def test_ready_status_watchdog_stopping_arrive_as_datagrams(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    n = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "1000000"})
    assert n.enabled and n.watchdog_interval == 0.5
    assert n.ready("homing done")
    assert sock.recv(4096) == b"READY=1\nSTATUS=homing done"
    assert n.status("cycle 10\nbad")
    assert sock.recv(4096) == b"STATUS=cycle 10 bad"
    assert n.watchdog(now=100.0)
    assert sock.recv(4096) == b"WATCHDOG=1"
    assert not n.watchdog(now=100.4)  # within half the period: not sent
    assert n.watchdog(now=100.5)
    assert sock.recv(4096) == b"WATCHDOG=1"
    assert n.stopping("SIGTERM")
    assert sock.recv(4096) == b"STOPPING=1\nSTATUS=SIGTERM"
    assert n.sent == 5 and n.failed == 0
    n.close()


def test_abstract_namespace_socket() -> None:
    name = f"wamcell-test-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(b"\0" + name.encode())
    sock.settimeout(5)
    try:
        n = Notifier({"NOTIFY_SOCKET": "@" + name})
        assert n.ready()
        assert sock.recv(4096) == b"READY=1"
        n.close()
    finally:
        sock.close()


def test_without_systemd_nothing_is_sent_and_nothing_fails() -> None:
    n = Notifier({})
    assert not n.enabled and n.watchdog_interval is None
    assert n.ready() and n.status("x") and n.stopping()
    assert not n.watchdog(now=0.0)
    assert n.sent == 0


def test_a_vanished_socket_is_reported_not_raised(tmp_path: Path) -> None:
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "gone")})
    assert not n.ready()
    assert n.failed == 1
    n.close()


@pytest.mark.parametrize(("env", "want"), [
    ({"WATCHDOG_USEC": "2000000"}, 2.0),
    ({"WATCHDOG_USEC": "0"}, None),
    ({"WATCHDOG_USEC": "abc"}, None),
    ({}, None),
    ({"WATCHDOG_USEC": "500000", "WATCHDOG_PID": str(os.getpid())}, 0.5),
    ({"WATCHDOG_USEC": "500000", "WATCHDOG_PID": "1"}, None),  # someone else's watchdog
])
def test_watchdog_period_from_environment(env: dict[str, str], want: float | None) -> None:
    assert watchdog_period(env) == want


def test_unit_files_ship_type_notify_and_a_watchdog() -> None:
    arm = (UNITS / "wamcell-arm@.service").read_text()
    assert "Type=notify" in arm and "WatchdogSec=" in arm and "ExecReload=/bin/kill -HUP $MAINPID" in arm
    assert sorted(p.name for p in UNITS.glob("*.service")) == [
        "wamcell-arm@.service", "wamcell-galil-emu@.service", "wamcell-puck-emu@.service"]


@pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                    reason="systemd-analyze not installed (apt-get install -y systemd)")
@pytest.mark.parametrize("unit", ["wamcell-arm@left", "wamcell-puck-emu@left", "wamcell-galil-emu@left"])
def test_systemd_analyze_verify_is_silent(unit: str) -> None:
    # verify exits 0 on non-fatal mistakes (unknown keys): any output at all is a failure.
    r = subprocess.run(["systemd-analyze", "verify", f"./{unit}.service"], check=False, cwd=UNITS,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stdout + r.stderr
