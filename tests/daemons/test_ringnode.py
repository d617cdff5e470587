"""The daemon's ring port over shm_ring (in-memory backend, simulated time)."""

from __future__ import annotations

import asyncio

import numpy as np

from daemons.arm.ports import PeerRecord
from daemons.arm.ringnode import NodeRing
from daemons.states import State
from shm_ring.config import RingConfig
from shm_ring.factory import make_node
from shm_ring.memory import MemoryRing
from wamcell.clock import SimClock, run_sim

T = 0.002


def _pose(x: float) -> tuple[float, ...]:
    m = np.eye(4)
    m[:3, :3] = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]
    m[:3, 3] = [x, 0.2, 0.6]
    return tuple(m.ravel())


def test_records_states_and_the_trigger_cross_the_ring() -> None:
    async def main() -> None:
        clock, memory = SimClock(), MemoryRing()
        nodes = [make_node(RingConfig(node_id=i, nodes=(0, 1), transport="memory", period_s=T), clock,
                           memory=memory, incarnation=i + 1) for i in range(2)]
        for n in nodes:
            await n.open()
        left = NodeRing(nodes[0], peer_id=1, peer_side="right", period_s=T)
        right = NodeRing(nodes[1], peer_id=0, peer_side="left", period_s=T)
        try:
            assert right.peer() is None
            for k in range(5):
                t = 1.0 + k * T
                trigger = 1.1 if k >= 2 else None
                await left.publish(PeerRecord("left", k, t, State.WAIT_TRIGGER, _pose(0.1), _pose(0.7),
                                              trigger, twist=(0.1, 0, 0, 0, 0, 0.2)))
                await right.publish(PeerRecord("right", k, t, State.SAFE_HOLD, _pose(-0.1), _pose(0.69),
                                               None))
                await asyncio.sleep(T)
            seen = right.peer()
            assert seen is not None and seen.age_s < 0.01
            rec = seen.record
            assert rec.state == State.WAIT_TRIGGER and rec.healthy
            assert np.allclose(rec.object, _pose(0.7)) and np.allclose(rec.tool, _pose(0.1))
            assert np.allclose(rec.twist, (0.1, 0, 0, 0, 0, 0.2))
            assert rec.trigger_at is not None and abs(rec.trigger_at - 1.1) < 1e-9  # same cycle on both
            back = left.peer()
            assert back is not None and back.record.state == State.SAFE_HOLD
            await right.publish(PeerRecord("right", -1, 1.02, State.FAULT, _pose(0), _pose(0), None,
                                           healthy=False, reason="bus off"))
            await asyncio.sleep(T)
            gone = left.peer()
            assert gone is not None and gone.record.state == State.FAULT and not gone.record.healthy
        finally:
            for n in nodes:
                await n.close()

    run_sim(main())
