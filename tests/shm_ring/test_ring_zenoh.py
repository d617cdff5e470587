"""The zenoh ring between processes on 127.0.0.1: SHM and plain TCP, liveliness, peer death."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from ring_procs import Spawn

from shm_ring.config import RingConfig, ZenohConfig
from shm_ring.node import RingNode
from shm_ring.record import SharedState
from shm_ring.shmclean import remove_segments, stale_segments
from shm_ring.zenoh_backend import ZenohBackend, zenoh_settings
from wamcell.clock import RealClock
from wamcell.config import from_mapping
from wamcell.errors import ConfigError, LinkClosed, LinkError

#: separate processes over zenoh on loopback
pytestmark = pytest.mark.integration

SHM = Path("/dev/shm")


def _cfg(node_id: int, **zenoh: Any) -> RingConfig:
    return RingConfig(node_id=node_id, nodes=(0, 1), stale_after_s=0.1, watch_period_s=0.01,
                      heartbeat_s=0.02, zenoh=ZenohConfig(**zenoh))


def test_settings_are_explicit_unicast_peer_only() -> None:
    s = zenoh_settings(ZenohConfig(listen=("tcp/127.0.0.1:0",), connect=("tcp/127.0.0.1:7447",)))
    assert s["mode"] == "peer"
    assert s["scouting/multicast/enabled"] is False and s["scouting/gossip/enabled"] is False
    assert s["listen/endpoints"] == ["tcp/127.0.0.1:0"] and s["connect/endpoints"] == ["tcp/127.0.0.1:7447"]
    assert s["transport/shared_memory/enabled"] is True and s["transport/link/tx/lease"] == 1000
    # No endpoints given means none: zenoh's default would listen on every interface.
    assert zenoh_settings(ZenohConfig())["listen/endpoints"] == []
    # The ordinary transport by default (a full socket drops, never blocks the loop);
    # low latency on request, with QoS off as zenoh requires.
    assert s["transport/unicast/lowlatency"] is False and s["transport/unicast/qos/enabled"] is True
    fast = zenoh_settings(ZenohConfig(lowlatency=True))
    assert fast["transport/unicast/lowlatency"] is True and fast["transport/unicast/qos/enabled"] is False
    # The (read-only) admin space is on only to learn an OS-chosen port.
    assert s["adminspace/enabled"] is True and s["adminspace/permissions"]["write"] is False
    assert zenoh_settings(ZenohConfig(listen=("tcp/127.0.0.1:7447",)))["adminspace/enabled"] is False


@pytest.mark.parametrize("endpoint", [
    "tcp/224.0.0.224:7447", "tcp/[ff02::1]:7447", "udp/224.0.0.224:7447", "127.0.0.1:7447", "tcp/",
])
def test_multicast_and_implicit_endpoints_are_refused(endpoint: str) -> None:
    with pytest.raises(ConfigError, match=r"listen\[0\]"):
        ZenohConfig(listen=(endpoint,))


def test_ring_config_from_toml_mapping_names_the_key() -> None:
    cfg = from_mapping(RingConfig, {"node_id": 1, "zenoh": {"connect": ["tcp/127.0.0.1:7447"]}})
    assert cfg.zenoh.connect == ("tcp/127.0.0.1:7447",) and cfg.peers == (0,)
    assert cfg.detection_bound_s == pytest.approx(0.06)
    with pytest.raises(ConfigError, match="stale_after_s"):
        from_mapping(RingConfig, {"stale_after_s": -1})
    with pytest.raises(ConfigError, match="nodes"):
        RingConfig(node_id=3, nodes=(0, 1))


async def test_backend_errors_are_typed(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[float] = []
    monkeypatch.setattr("shm_ring.zenoh_backend.clean_stale_segments",
                        lambda *, min_age_s: calls.append(min_age_s) or [])
    backend = ZenohBackend(ZenohConfig(listen=("tcp/127.0.0.1:0",)), "errs")
    with pytest.raises(LinkClosed):
        backend.publish(b"x")
    async with RingNode(_cfg(0, listen=("tcp/127.0.0.1:0",)), backend, RealClock(spin_s=0)):
        assert calls == [10.0]                       # stale segments cleaned before opening
        [loc] = backend.locators()
        assert loc.startswith("tcp/127.0.0.1:") and not loc.endswith(":0")
        with pytest.raises(LinkError, match="already used"):
            await backend.open(0, None)  # type: ignore[arg-type]
        # A second session on the same port cannot listen: a LinkError, not a hang.
        clash = ZenohBackend(ZenohConfig(listen=(loc,), shared_memory=False), "errs")
        with pytest.raises(LinkError, match="cannot open session"):
            await clash.open(1, None)  # type: ignore[arg-type]
    with pytest.raises(LinkClosed):
        backend.publish(b"x")


@pytest.mark.parametrize("shm", [True, False], ids=["shm", "tcp"])
async def test_two_processes_see_each_others_writes(spawn: Spawn, shm: bool) -> None:
    flags = [] if shm else ["--no-shm"]
    child = await spawn("--node", "1", "--listen", "tcp/127.0.0.1:0", "--echo", *flags)
    [loc] = (await child.event("ready"))["locators"]
    cfg = _cfg(0, connect=(loc,), shared_memory=shm)
    async with RingNode(cfg, ZenohBackend(cfg.zenoh, cfg.name), RealClock(spin_s=0)) as node:
        await node.wait_for_peers(timeout=20)
        for k in range(1, 21):
            node.publish(k, SharedState(object_pos=(float(k), 1.0, 2.0)))
            await node.wait_until(lambda k=k: node.slot(1).record.state.object_pos  # type: ignore[misc, union-attr]
                                  == (float(k), 1.0, 2.0), timeout=10)
        rec = node.require(1)
        assert abs(node.clock.now() - rec.timestamp) < 1.0   # one host: the same monotonic clock
        assert node.stats.malformed == 0 and node.stats.received > 20
        assert (node.stats.received_shm > 0) == shm
        node._backend.publish(b"not a record")               # garbage on our slot
        # then one more record, echoed: the child has read the garbage once it echoes this
        # (one publisher, one session: delivered in order); waiting on a count alone raced it
        node.publish(21, SharedState(object_pos=(21.0, 1.0, 2.0)))
        await node.wait_until(lambda: node.slot(1).record.state.object_pos  # type: ignore[union-attr]
                              == (21.0, 1.0, 2.0), timeout=10)
        await node.wait_until(lambda: node.stats.received > 40, timeout=10)
        assert await child.terminate() == 0
        loss = await node.wait_peer_lost(timeout=5)
        assert loss.node_id == 1 and "gone" in loss.reason    # clean close drops liveliness at once
    done = await child.event("done")
    assert done["stats"]["malformed"] == 1 and done["stats"]["received"] > 20
    assert (done["stats"]["received_shm"] > 0) == shm and (done["shm_sent"] > 0) == shm


async def test_lowlatency_and_ordinary_nodes_still_meet_over_a_unix_socket(spawn: Spawn,
                                                                             tmp_path: Path) -> None:
    # A config mismatch must not silently split the ring: zenoh falls back to the ordinary
    # transport. Over a unix-socket endpoint, the faster choice on one host.
    endpoint = f"unixsock-stream/{tmp_path / 'ring.sock'}"
    child = await spawn("--node", "1", "--listen", endpoint, "--echo")
    assert (await child.event("ready"))["locators"] == [endpoint]
    cfg = _cfg(0, connect=(endpoint,), lowlatency=True)
    async with RingNode(cfg, ZenohBackend(cfg.zenoh, cfg.name), RealClock(spin_s=0)) as node:
        await node.wait_for_peers(timeout=20)
        node.publish(1, SharedState(object_pos=(7.0, 0.0, 0.0)))
        await node.wait_until(lambda: node.slot(1).record.state.object_pos == (7.0, 0.0, 0.0),  # type: ignore[union-attr]
                              timeout=10)
        assert node.stats.received_shm > 0
        assert await child.terminate() == 0


async def test_killed_peer_detected_within_the_bound(spawn: Spawn) -> None:
    cfg = _cfg(0, listen=("tcp/127.0.0.1:0",))
    backend = ZenohBackend(cfg.zenoh, cfg.name)
    async with RingNode(cfg, backend, RealClock(spin_s=0)) as node:
        [loc] = backend.locators()
        child = await spawn("--node", "1", "--connect", loc)
        await node.wait_for_peers(timeout=20)
        first = node.require(1).seq
        await node.wait_record(1, first + 50, timeout=10)    # it is cycling
        child.signal(signal.SIGKILL)
        t_kill = node.clock.now()
        loss = await node.wait_peer_lost(timeout=5)
        assert loss.node_id == 1
        assert loss.at - t_kill <= cfg.detection_bound_s, loss
        await child.finish()
        assert child.proc.returncode == -signal.SIGKILL


async def test_frozen_peer_goes_stale_then_recovers(spawn: Spawn) -> None:
    cfg = _cfg(0, listen=("tcp/127.0.0.1:0",), shared_memory=False, lease_s=30.0)
    backend = ZenohBackend(cfg.zenoh, cfg.name)
    async with RingNode(cfg, backend, RealClock(spin_s=0)) as node:
        [loc] = backend.locators()
        child = await spawn("--node", "1", "--connect", loc, "--no-shm")
        await node.wait_for_peers(timeout=20)
        child.signal(signal.SIGSTOP)                       # socket stays open: only staleness tells
        t_stop = node.clock.now()
        try:
            loss = await node.wait_peer_lost(timeout=5)
        finally:
            child.signal(signal.SIGCONT)
        assert "stale" in loss.reason and loss.at - t_stop <= cfg.detection_bound_s
        await node.wait_until(lambda: not node.slot(1).lost, timeout=10)
        assert node.slot(1).alive is True
        assert await child.terminate() == 0


async def test_trigger_fires_in_the_same_cycle_in_two_processes(spawn: Spawn) -> None:
    period = 0.002
    common = ("--cycles", "400", "--spin", "0.0005", "--period", str(period))
    a = await spawn("--node", "0", "--listen", "tcp/127.0.0.1:0", *common)
    [loc] = (await a.event("ready"))["locators"]
    b = await spawn("--node", "1", "--connect", loc, "--arm-at", "100", "--lead", "50", *common)
    fa, fb = await a.event("fired"), await b.event("fired")
    assert fa["trigger"][:2] == fb["trigger"][:2] == [1, 1] and fa["late"] == fb["late"] == 0
    # Scheduled cycle starts (free of wake-up jitter) at most half a period apart, plus a margin
    # for the offset estimate over a real, jittery link.
    assert abs(fa["t_sched"] - fb["t_sched"]) <= period / 2 + 0.0005, (fa, fb)
    assert await a.finish() == 0 and await b.finish() == 0


async def test_killed_process_segments_are_found_stale_and_removed(spawn: Spawn) -> None:
    before = set(os.listdir(SHM))
    child = await spawn("--node", "1", "--listen", "tcp/127.0.0.1:0", "--wait-peer", "60")
    await child.event("ready")
    mine = {SHM / n for n in set(os.listdir(SHM)) - before}
    child.signal(signal.SIGKILL)
    await child.finish()
    assert mine, "a zenoh SHM node creates segments"
    stale = set(stale_segments(SHM, min_age_s=0)) & mine   # others' new segments are not ours
    assert stale, f"killed process left {mine}, none found stale"
    assert set(remove_segments(stale)) == stale and not any(p.exists() for p in stale)


def test_zenoh_config_dataclass_is_frozen() -> None:
    cfg = ZenohConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.lease_s = 2.0  # type: ignore[misc]


def test_open_timeout_is_a_link_error_and_the_process_still_exits() -> None:
    # In a child, so that a session opened by the executor thread after the timeout cannot
    # outlive the test (the backend closes it when it arrives).
    script = (
        "import asyncio\n"
        "from shm_ring.config import ZenohConfig\n"
        "from shm_ring.zenoh_backend import ZenohBackend\n"
        "from wamcell.errors import LinkError\n"
        "async def main():\n"
        "    b = ZenohBackend(ZenohConfig(listen=('tcp/127.0.0.1:0',), open_timeout_s=1e-6), 'late')\n"
        "    try:\n"
        "        await b.open(0, None)\n"
        "    except LinkError as e:\n"
        "        print('LinkError', e)\n"
        "    await asyncio.sleep(0.3)\n"   # the session arrives meanwhile and is closed
        "asyncio.run(main())\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                         check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("LinkError zenoh ring: cannot open session")
