"""``wamcell-arm``: the daemon config (sections, overrides, errors), exit codes, the configs
``wamcell run --realtime`` writes, and the shipped lab configs and unit files."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import lab_configs as shipped
import pytest

from daemons.arm.__main__ import main
from daemons.arm.app import EXIT_CONFIG, EXIT_START
from daemons.arm.config import ArmConfig, load, load_scenario, scenario_path
from experiments.realtime import arm_config, dump_toml
from shm_ring import keys
from wamcell.config import load_config
from wamcell.errors import ConfigError
from wamcell.protocols.status import CellReady
from wamcell.scenario import load_named

SHIPPED = Path(__file__).resolve().parents[3] / "daemons" / "systemd"
READY = CellReady(can={"left": "socketcand://127.0.0.1:1/left", "right": "socketcand://127.0.0.1:2/right"},
                  galil={"left": "tcp://127.0.0.1:3", "right": "tcp://127.0.0.1:4"},
                  home={"left": [0.1] * 7, "right": [0.2] * 7})


def test_bad_config_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "left.toml"
    cfg.write_text('side = "middle"\n')
    assert main(["--config", str(cfg)]) == EXIT_CONFIG
    err = capsys.readouterr().err
    assert "side" in err and "middle" in err


def test_the_right_arm_must_be_ring_node_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "right.toml"
    cfg.write_text('side = "right"\n')
    assert main(["--config", str(cfg)]) == EXIT_CONFIG
    assert "ring.node_id" in capsys.readouterr().err


@pytest.mark.parametrize(("override", "key"), [
    ("can.url=udp_multicast://x", "can.url"), ("loop.period_s=0.5", "loop.period_s"),
    ("ring.zenoh.listen=['udp/224.0.0.1:7447']", "ring.zenoh.listen"), ("pucks.home=[1, 2]", "pucks.home"),
    ("rail.home_speed=-1", "rail.home_speed"), ("loop.rt_priority=100", "loop.rt_priority"),
])
def test_overrides_are_checked_and_name_their_key(override: str, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        load(None, [override])
    assert key.rsplit(".", maxsplit=1)[-1] in str(err.value)


def test_scenario_paths_are_relative_to_the_config_file(tmp_path: Path) -> None:
    cfg = load(None, ["scenario=exp/insertion.toml"])
    assert scenario_path(cfg, tmp_path / "left.toml") == str(tmp_path / "exp" / "insertion.toml")
    assert scenario_path(load(None), tmp_path / "left.toml") == "insertion"  # a shipped name
    with pytest.raises(ConfigError, match="planar"):
        load_scenario(load(None, ["scenario=planar"]), None)
    assert load_scenario(load(None, ["loop.period_s=0.004"]), None).period_s == 0.004


def test_check_prints_the_effective_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--check", "--set", "side=right", "--set", "ring.node_id=1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["config"]["side"] == "right" and out["period_s"] == 0.002


def test_an_unreachable_bus_is_a_start_failure(tmp_path: Path) -> None:
    cfg = tmp_path / "left.toml"
    # nothing listens on port 1; the result file still says why
    cfg.write_text('side = "left"\n[can]\nurl = "socketcand://127.0.0.1:1/can0"\nconnect_timeout_s = 0.5\n'
                   f'[telemetry]\nresult = "{tmp_path / "r.json"}"\n'
                   '[loop]\npeer_wait_s = 0\n[ring.zenoh]\nlisten = ["tcp/127.0.0.1:0"]\n')
    assert main(["--config", str(cfg)]) == EXIT_START
    result = json.loads((tmp_path / "r.json").read_text())
    assert result["exit"] == EXIT_START and "127.0.0.1:1" in result["reason"] and not result["completed"]


def test_realtime_writes_configs_the_daemon_loads(tmp_path: Path) -> None:
    sc = load_named("insertion")
    rings = {"left": {"zenoh": {"listen": ["tcp/127.0.0.1:0"]}},
             "right": {"zenoh": {"connect": ["tcp/127.0.0.1:7447"]}}}
    for side in ("left", "right"):
        path = tmp_path / f"{side}.toml"
        path.write_text(dump_toml(arm_config(side, sc, READY, tmp_path, ring=rings[side], period_s=0.004)))
        cfg = load_config(ArmConfig, path)
        assert cfg.side == side and cfg.can.url == READY.can[side] and cfg.rail.url == READY.galil[side]
        assert cfg.pucks.home == (0.1 if side == "left" else 0.2,) * 7
        assert cfg.is_leader == (side == "left") and cfg.ring.node_id == (0 if side == "left" else 1)
        assert cfg.loop.period_s == 0.004 and cfg.telemetry.mcap == str(tmp_path / f"{side}.mcap")
    assert load_config(ArmConfig, tmp_path / "right.toml").ring.zenoh.connect == ("tcp/127.0.0.1:7447",)


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_shipped_lab_configs_load(side: str, tmp_path: Path) -> None:
    path = shipped.install(tmp_path, side)
    cfg = load(path)
    assert cfg.side == side and cfg.can.url == "socketcan://can0"
    assert load_scenario(cfg, SHIPPED / f"{side}.toml").name == "insertion"
    # across the two PCs the ring is authenticated (issue 17): mutual TLS, zenoh's login, the ACL
    z = cfg.ring.zenoh
    assert z.listen or z.connect
    assert all(ep.startswith("tls/") for ep in (*z.listen, *z.connect))
    assert z.usrpwd_file == str(tmp_path / "ring" / "ring.users") and z.tls_dir == str(tmp_path / "ring")
    assert z.acl


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_shipped_lab_configs_refuse_to_start_without_their_credentials(
        side: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = shipped.install(tmp_path, side, make_keys=False)
    assert main(["--config", str(path), "--check"]) == EXIT_CONFIG
    err = capsys.readouterr().err.strip()
    assert "usrpwd_file" in err and "ring.users" in err and len(err.splitlines()) == 1
    assert keys.main([str(tmp_path / "ring"), "--san", "192.168.1.10"]) == 0
    (tmp_path / "ring" / "ring.users").chmod(0o644)  # a loose secret is refused too
    assert main(["--config", str(path), "--check"]) == EXIT_CONFIG
    assert "mode 0600" in capsys.readouterr().err


def test_the_unit_file_runs_the_program_with_its_config() -> None:
    unit = (SHIPPED / "wamcell-arm@.service").read_text()
    assert "ExecStart=/usr/bin/env wamcell-arm --config /etc/wamcell/%i.toml" in unit
    assert "Type=notify" in unit and "WatchdogSec=" in unit and "ExecReload=/bin/kill -HUP $MAINPID" in unit
    scripts = tomllib.loads((SHIPPED.parents[1] / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["wamcell-arm"] == "daemons.arm.__main__:main"
