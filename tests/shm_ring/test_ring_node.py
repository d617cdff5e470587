"""Two ring nodes in one process on the in-memory ring and simulated time (deterministic)."""

from __future__ import annotations

import asyncio

import pytest
from ring_support import PERIOD, Trace, cycle_loop, sim_config, sim_pair

from shm_ring.node import RingNode
from shm_ring.record import RingRecord, SharedState, TriggerWire, encode
from wamcell.clock import SimClock, run_sim
from wamcell.errors import LinkTimeout, PeerError, ProtocolError
from wamcell.states import State


def test_each_node_sees_the_others_writes() -> None:
    async def body() -> None:
        _, a, b = sim_pair()
        async with a, b:
            sent = a.publish(5, SharedState(phase=State.HOLD, object_pos=(0.1, 0.2, 0.3), rail_pos=0.5))
            got = await b.wait_record(0, after_seq=0, timeout=1.0)
            assert got == sent and b.require(0) == sent
            b.publish(9, SharedState(tool_pos=(1.0, 2.0, 3.0)))
            back = await a.wait_record(1, after_seq=0, timeout=1.0)
            assert back.state.tool_pos == (1.0, 2.0, 3.0) and back.cycle == 9 and back.node_id == 1
            view = a.slot(1)
            assert view.alive is True and not view.stale and view.age_s == 0.0
            assert a.stats.published == 1 and a.stats.received == 1
    run_sim(body())


def test_age_and_staleness_follow_the_clock() -> None:
    async def body() -> None:
        _, a, b = sim_pair(heartbeat_s=0)
        clock = a.clock
        async with a, b:
            a.publish(0, SharedState())
            rec = await b.wait_record(0, 0, 1.0)
            t_rx = clock.now()
            await clock.sleep_until(t_rx + 0.015)
            view = b.slot(0)
            assert view.age_s == pytest.approx(0.015) and not view.stale and view.record == rec
            await clock.sleep_until(t_rx + 0.021)
            assert b.slot(0).stale
            with pytest.raises(PeerError, match="stale"):
                b.require(0)
    run_sim(body())


def test_latency_is_honoured_on_virtual_time() -> None:
    async def body() -> float:
        _, a, b = sim_pair(latency_s=0.0003)
        async with a, b:
            sent = a.publish(0, SharedState())
            await b.wait_record(0, 0, 1.0)
            return b.slot(0).received_at - sent.timestamp  # type: ignore[operator]
    assert run_sim(body()) == pytest.approx(0.0003)


def test_require_before_any_record_and_wait_for_peers_timeout() -> None:
    async def body() -> None:
        _, a, b = sim_pair(heartbeat_s=0)
        async with a, b:
            with pytest.raises(PeerError, match="no record from node 1"):
                a.require(1)
            with pytest.raises(PeerError, match=r"node\(s\) \[1\]"):
                await a.wait_for_peers(timeout=0.05)
            with pytest.raises(ProtocolError, match="not a peer"):
                a.slot(7)
    run_sim(body())


def test_heartbeat_keeps_an_idle_node_fresh() -> None:
    async def body() -> None:
        _, a, b = sim_pair()  # heartbeat 10 ms < stale 20 ms
        async with a, b:
            await b.wait_for_peers(timeout=0.1)
            await asyncio.sleep(0.2)
            view = b.slot(0)
            assert not view.stale and view.record is not None and view.record.heartbeat
            assert a.stats.heartbeats >= 15 and b.losses == ()
    run_sim(body())


# -- the shared trigger (A.3) ----------------------------------------------------------------


_Run = tuple[Trace, Trace, RingNode, RingNode]


def _run_trigger(latency_s: float, *, b_start_cycle: int = 0, b_phase_s: float = 0.0,
                 arm_at: int = 30, lead: int = 20, cycles: int = 120) -> _Run:
    async def body() -> _Run:
        _, a, b = sim_pair(latency_s)
        clock = SimClock()

        def arm(node: RingNode, cycle: int) -> None:
            if cycle == arm_at:
                node.arm_trigger(cycle + lead)

        async with a, b:
            t0 = clock.now() + 0.01
            ta, tb = await asyncio.gather(
                cycle_loop(a, clock, start_cycle=0, cycles=cycles, t0=t0, on_cycle=arm),
                cycle_loop(b, clock, start_cycle=b_start_cycle, cycles=cycles, t0=t0 + b_phase_s),
            )
            return ta, tb, a, b
    return run_sim(body())


@pytest.mark.parametrize("latency_s", [0.0, 0.0003, 0.0009])
def test_trigger_fires_in_the_same_cycle_on_both_nodes(latency_s: float) -> None:
    ta, tb, a, b = _run_trigger(latency_s)
    (ca, t_a), (cb, t_b) = ta.first_fired(), tb.first_fired()
    assert ca == cb == 50 and t_a == t_b
    # From then on both index the same trajectory point every cycle.
    assert [r[3] for r in ta.rows] == [r[3] for r in tb.rows]
    assert a.trigger_acknowledged() and b.trigger_acknowledged()
    assert b.stats.late_triggers == 0


def test_trigger_with_different_counters_meets_at_the_same_instant() -> None:
    ta, tb, _, _ = _run_trigger(0.0002, b_start_cycle=100_000)
    (ca, t_a), (cb, t_b) = ta.first_fired(), tb.first_fired()
    assert (ca, cb) == (50, 100_050) and t_a == t_b


@pytest.mark.parametrize("phase_s", [0.0004, 0.0009, 0.0013, 0.0019])
def test_trigger_with_a_phase_offset_fires_in_the_nearest_cycle(phase_s: float) -> None:
    ta, tb, _, _ = _run_trigger(0.0001, b_phase_s=phase_s)
    (_, t_a), (_, t_b) = ta.first_fired(), tb.first_fired()
    assert abs(t_a - t_b) <= PERIOD / 2 + 0.0001 + 1e-12


def test_trigger_arriving_late_catches_up_on_the_trajectory_index() -> None:
    # 7 ms latency, 2-cycle lead: node 1 learns of the trigger ~2 cycles after it took effect.
    ta, tb, _, b = _run_trigger(0.007, lead=2, cycles=80)
    (ca, _), (cb, _) = ta.first_fired(), tb.first_fired()
    assert ca == 32 and cb > ca
    assert b.stats.late_triggers == 1 and b.trigger is not None and b.trigger.late_cycles == cb - 32
    assert next(i for _, _, f, i in tb.rows if f) == cb - 32   # starts mid-ramp, not at 0
    index_a = {t: i for _, t, _, i in ta.rows}
    for _, t, _, i in tb.rows:
        if i is not None:
            assert i == index_a[t]  # once it knows, node 1 is on node 0's trajectory point


def test_disarm_cancels_on_both() -> None:
    async def body() -> tuple[bool, bool]:
        _, a, b = sim_pair()
        clock = a.clock

        def ctl(node: RingNode, cycle: int) -> None:
            if cycle == 5:
                node.arm_trigger(40)
            if cycle == 15:
                node.disarm_trigger()

        async with a, b:
            t0 = clock.now()
            await asyncio.gather(cycle_loop(a, clock, start_cycle=0, cycles=60, t0=t0, on_cycle=ctl),
                                 cycle_loop(b, clock, start_cycle=0, cycles=60, t0=t0))
            return a.fired(), b.fired()
    assert run_sim(body()) == (False, False)


def test_arm_trigger_needs_a_cycle_ahead() -> None:
    async def body() -> None:
        _, a, b = sim_pair()
        async with a, b:
            with pytest.raises(ProtocolError, match="before the first publish"):
                a.arm_trigger(10)
            a.publish(10, SharedState())
            with pytest.raises(ProtocolError, match="not ahead"):
                a.arm_trigger(10)
            with pytest.raises(ProtocolError, match="cycle 9 after cycle 10"):
                a.publish(9, SharedState())
    run_sim(body())


# -- liveliness and peer loss ----------------------------------------------------------------


async def _cycling(node: RingNode, stop: asyncio.Event) -> None:
    cycle = 0
    while not stop.is_set():
        node.publish(cycle, SharedState())
        cycle += 1
        await node.clock.sleep_until(node.clock.now() + PERIOD)


@pytest.mark.parametrize(("announce", "reason"), [(True, "liveliness dropped"), (False, "stale")])
def test_peer_death_is_detected_within_the_bound(announce: bool, reason: str) -> None:
    async def body() -> None:
        ring, a, b = sim_pair(latency_s=0.0001)
        stop = asyncio.Event()
        async with a, b:
            task = asyncio.create_task(_cycling(b, stop))
            await a.wait_for_peers(timeout=0.1)
            await asyncio.sleep(0.05)
            last_rx = a.slot(1).received_at
            ring.kill(1, announce=announce)
            loss = await a.wait_peer_lost(timeout=1.0)
            assert loss.node_id == 1 and reason in loss.reason
            assert last_rx is not None and loss.at - last_rx <= a.config.detection_bound_s + 1e-9
            if announce:
                assert loss.at - last_rx <= 0.001
            with pytest.raises(PeerError, match=reason):
                a.require(1)
            stop.set()
            await task
    run_sim(body())


def test_clean_close_is_seen_as_gone_and_a_restart_as_a_new_incarnation() -> None:
    async def body() -> None:
        ring, a, b = sim_pair()
        async with a:
            async with b:
                b.publish(500, SharedState())
                await a.wait_record(1, 0, 1.0)
            loss = await a.wait_peer_lost(timeout=1.0)
            assert "liveliness dropped" in loss.reason
            b2 = RingNode(sim_config(1), ring.backend(1), a.clock, incarnation=201)
            async with b2:
                b2.publish(0, SharedState())  # seq starts again at 1, counter at 0
                rec = await a.wait_until(lambda: a.slot(1).record.incarnation == 201, 1.0)  # type: ignore[func-returns-value, union-attr]
                assert rec is None and a.require(1).seq == 1 and a.stats.restarts == 1
    run_sim(body())


# -- bad input -------------------------------------------------------------------------------


def test_malformed_record_is_counted_and_raised_until_a_good_one() -> None:
    async def body() -> None:
        ring, a, b = sim_pair()
        async with a, b:
            b.publish(1, SharedState())
            good = await a.wait_record(1, 0, 1.0)
            ring.inject(0, 1, b"WR\x03\x00" + bytes(224))       # a newer layout
            await a.wait_until(lambda: a.slot(1).error is not None, 1.0)
            with pytest.raises(ProtocolError, match="incompatible layout version 3"):
                a.require(1)
            assert a.slot(1).record == good  # the last good record is kept, nothing lost
            b.publish(2, SharedState())
            await a.wait_record(1, good.seq, 1.0)
            assert a.require(1).cycle == 2 and a.stats.malformed == 1
    run_sim(body())


def test_record_claiming_another_slot_duplicates_and_gaps() -> None:
    async def body() -> None:
        ring, a, b = sim_pair(heartbeat_s=0)
        async with a, b:
            forged = encode(RingRecord(node_id=0, incarnation=200, seq=1, cycle=0, timestamp=0.0))
            ring.inject(0, 1, forged)                            # on slot 1, claims node 0
            await a.wait_until(lambda: a.stats.malformed == 1, 1.0)
            with pytest.raises(ProtocolError, match="claims node 0"):
                a.require(1)
            for seq in (5, 5, 3, 9):
                ring.inject(0, 1, encode(RingRecord(1, 200, seq, seq, 0.0)))
            await a.wait_until(lambda: a.stats.received == 5, 1.0)
            assert a.require(1).seq == 9
            assert (a.stats.duplicates, a.stats.missed) == (2, 3)   # 5 again, 3 old; 6, 7, 8 missed
            ring.inject(0, 0, encode(RingRecord(0, 300, 1, 0, 0.0, TriggerWire())))  # on own slot
            await a.wait_until(lambda: a.stats.received == 6, 1.0)
            with pytest.raises(ProtocolError, match="writes this node's slot 0"):
                a.require(1)
    run_sim(body())


def test_runs_are_identical_bit_for_bit() -> None:
    first = _run_trigger(0.0003)
    again = _run_trigger(0.0003)
    assert first[0].rows == again[0].rows and first[1].rows == again[1].rows


def test_wait_until_times_out_with_a_link_timeout() -> None:
    async def body() -> None:
        _, a, b = sim_pair()
        async with a, b:
            with pytest.raises(LinkTimeout):
                await a.wait_until(lambda: False, 0.01)
    run_sim(body())


def test_factory_picks_the_backend_by_config() -> None:
    import subprocess
    import sys

    from shm_ring import MemoryConfig, MemoryRing, make_backend, make_node
    from shm_ring.memory import MemoryBackend
    from wamcell.errors import ConfigError

    ring = MemoryRing.from_config(MemoryConfig(latency_s=0.001))
    assert ring.latency_s == 0.001
    node = make_node(sim_config(1), SimClock(), memory=ring)
    assert isinstance(node._backend, MemoryBackend) and node.node_id == 1
    with pytest.raises(ConfigError, match="MemoryRing"):
        make_backend(sim_config(0))
    # The simulated-time runner never loads zenoh: importing shm_ring does not.
    out = subprocess.run([sys.executable, "-c", "import sys, shm_ring; print('zenoh' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _plain_checked(node: RingNode, node_id: int) -> object:
    """What the arm's port did before checked_slot: require (its PeerError ignored), then slot."""
    try:
        node.require(node_id)
    except PeerError:
        pass
    except ProtocolError as e:
        return f"ProtocolError: {e}"
    return node.slot(node_id)


def _checked(node: RingNode, node_id: int) -> object:
    try:
        return node.checked_slot(node_id)
    except ProtocolError as e:
        return f"ProtocolError: {e}"


def test_checked_slot_is_require_then_slot() -> None:
    """One view with require's ProtocolErrors, in every state a slot goes through: never seen,
    fresh, stale, malformed, claimed by another node, this node's own slot written."""
    async def body() -> list[object]:
        ring, a, b = sim_pair(heartbeat_s=0)
        seen: list[object] = []

        def look() -> None:
            got, want = _checked(a, 1), _plain_checked(a, 1)
            assert got == want
            seen.append(got)

        async with a, b:
            look()                                                 # never seen
            b.publish(1, SharedState())
            good = await a.wait_record(1, 0, 1.0)
            look()                                                 # fresh
            await a.clock.sleep_until(a.clock.now() + 0.05)
            look()                                                 # stale
            ring.inject(0, 1, b"WR\x03\x00" + bytes(224))
            await a.wait_until(lambda: a.slot(1).error is not None, 1.0)
            look()                                                 # malformed
            b.publish(2, SharedState())
            await a.wait_record(1, good.seq, 1.0)
            look()
            ring.inject(0, 0, encode(RingRecord(0, 300, 1, 0, 0.0, TriggerWire())))
            await a.wait_until(lambda: a._conflict is not None, 1.0)
            look()                                                 # own slot written
        return seen
    seen = run_sim(body())
    assert [isinstance(s, str) for s in seen] == [False, False, False, True, False, True]
    assert seen[2].stale and seen[1].record is not None  # type: ignore[attr-defined]
