"""Issue 17: no motion without an operator after a fault. A fault exit (3) latches on disk; a
restart (systemd's or anyone's) refuses to start -- nothing opened, the Galil never contacted,
so no HM/PA -- until ``wamcell-arm --ack-fault``; the unit never restarts after exit 3.

The "sled idle for 30 s after exit 3 and a restart" of the issue is shown without waiting 30 s:
the mechanism is time-independent (the restarted process exits before it opens any link), so the
test checks that the restarted daemon has exited and that the Galil's listener saw no connection
at all, which bounds the sled's motion for any length of time.
"""

from __future__ import annotations

import asyncio
import configparser
import json
import socket
import stat
import threading
from pathlib import Path

import lab_configs as shipped
import pytest

from daemons.arm.__main__ import main
from daemons.arm.app import EXIT_FAULT, EXIT_START, ArmProcess, Outcome
from daemons.arm.config import load
from daemons.arm.latch import FaultLatch
from wamcell.scenario import load_named

UNITS = Path(__file__).resolve().parents[2] / "daemons" / "systemd"


class GalilListener:
    """A TCP listener standing in for the Galil: counts connections and bytes."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen()
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self.bytes = 0
        self._stop = False
        self._t = threading.Thread(target=self._serve, daemon=True)
        self._t.start()

    def _serve(self) -> None:
        while not self._stop:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.connections += 1
            conn.settimeout(0.2)
            try:
                while data := conn.recv(4096):
                    self.bytes += len(data)
            except OSError:
                pass
            conn.close()

    def close(self) -> None:
        self._stop = True
        self._t.join(2)
        self.sock.close()


def _config(tmp_path: Path, galil_port: int) -> Path:
    cfg = tmp_path / "left.toml"
    cfg.write_text(f'side = "left"\nfault_latch = "{tmp_path / "left.fault"}"\n'
                   '[can]\nurl = "socketcand://127.0.0.1:1/can0"\nconnect_timeout_s = 0.5\n'
                   f'[rail]\nurl = "tcp://127.0.0.1:{galil_port}"\n'
                   '[loop]\npeer_wait_s = 0\n[ring.zenoh]\nlisten = ["tcp/127.0.0.1:0"]\n')
    return cfg


def test_a_fault_latches_and_the_restart_moves_nothing_until_acknowledged(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    galil = GalilListener()
    try:
        path = _config(tmp_path, galil.port)
        cfg = load(path)
        proc = ArmProcess(cfg, load_named("insertion"), "insertion")

        async def fault() -> Outcome:
            return Outcome(EXIT_FAULT, "VL2: velocity limit (3.1 m/s)")

        monkeypatch.setattr(proc, "_run", fault)
        assert asyncio.run(proc.run()).code == EXIT_FAULT
        latch = tmp_path / "left.fault"
        assert stat.S_IMODE(latch.stat().st_mode) == 0o600
        assert json.loads(latch.read_text())["reason"] == "VL2: velocity limit (3.1 m/s)"
        monkeypatch.undo()

        # the restart: exit 3 at once, the Galil never contacted (no HM, no PA, ever)
        assert main(["--config", str(path)]) == EXIT_FAULT
        assert galil.connections == 0 and galil.bytes == 0
        assert latch.exists()  # still latched: a second restart is refused the same way
        assert main(["--config", str(path)]) == EXIT_FAULT and galil.connections == 0

        # the operator acknowledges; the next start gets past the latch (here: no CAN bus → 4)
        assert main(["--config", str(path), "--ack-fault"]) == 0
        assert "VL2" in capsys.readouterr().out and not latch.exists()
        assert main(["--config", str(path)]) == EXIT_START
        assert not latch.exists()  # a defined non-fault end clears the run's own marker
    finally:
        galil.close()


def test_a_run_that_dies_without_a_defined_exit_stays_latched(tmp_path: Path) -> None:
    galil = GalilListener()
    try:
        path = _config(tmp_path, galil.port)
        FaultLatch(tmp_path / "left.fault", "left").running()  # what kill -9 mid-run leaves
        assert main(["--config", str(path)]) == EXIT_FAULT
        assert galil.connections == 0
    finally:
        galil.close()


def test_the_unit_never_restarts_after_a_fault_and_waits_long_enough_to_home(tmp_path: Path) -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str  # type: ignore[assignment,method-assign]
    unit.read_string((UNITS / "wamcell-arm@.service").read_text())
    svc = unit["Service"]
    assert "3" in svc["RestartPreventExitStatus"].split() and "2" in svc["RestartPreventExitStatus"].split()
    left = load(shipped.install(tmp_path, "left"))
    rail = load_named(left.scenario).rail
    speed = left.rail.home_speed or rail.home_speed
    homing_s = rail.track_m * rail.counts_per_m / speed  # from the far end of the track
    move_s = rail.initial_pa / rail.speed
    need = left.loop.peer_wait_s + homing_s + move_s + 30.0  # + puck start-up
    assert float(svc["TimeoutStartSec"].removesuffix("s")) >= need
