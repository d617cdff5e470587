"""``wamcell-arm``: configuration errors are exit 2 with one clear line."""

from __future__ import annotations

from pathlib import Path

import pytest

from daemons.arm.__main__ import main
from daemons.arm.config import ArmConfig
from daemons.realtime import arm_config
from daemons.scenario import load_named
from wamcell.config import load_config


def test_bad_config_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "left.toml"
    cfg.write_text('side = "middle"\n')
    assert main(["--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "side" in err and "middle" in err


def test_the_right_arm_must_be_ring_node_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "right.toml"
    cfg.write_text('side = "right"\n')
    assert main(["--config", str(cfg)]) == 2
    assert "ring.node_id" in capsys.readouterr().err


def test_realtime_writes_configs_the_daemon_loads(tmp_path: Path) -> None:
    ready = {"can": {"left": "socketcand://127.0.0.1:1/left", "right": "socketcand://127.0.0.1:2/right"},
             "galil": {"left": "tcp://127.0.0.1:3", "right": "tcp://127.0.0.1:4"},
             "home": {"left": [0.1] * 7, "right": [0.2] * 7}}
    sc = load_named("insertion")
    for side in ("left", "right"):
        path = tmp_path / f"{side}.toml"
        path.write_text(arm_config(side, sc, ready, tmp_path, 7447))
        cfg = load_config(ArmConfig, path)
        assert cfg.side == side and cfg.can == ready["can"][side]
        assert cfg.home == (0.1 if side == "left" else 0.2,) * 7
        assert cfg.leader == (side == "left") and cfg.ring.node_id == (0 if side == "left" else 1)
        endpoints = cfg.ring.zenoh.listen if side == "left" else cfg.ring.zenoh.connect
        assert endpoints == ("tcp/127.0.0.1:7447",)
