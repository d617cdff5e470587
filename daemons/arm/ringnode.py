"""The daemon's ``Ring`` port on a :class:`shm_ring.node.RingNode` (zenoh, or in memory).

Cycle numbers: the daemon's release points lie on multiples of the period of the shared clock
(``daemons.arm.daemon``), so ``round(t / period)`` numbers the same instant alike on both
arms; the ring's trigger is armed at such a cycle and read back in this node's numbering (the
node corrects a peer's counter offset itself). Task states travel as the ring's phases
(``SAFE_HOLD`` as ``HOLD`` with the ``SAFE_HOLD`` health bit; ``FAULT`` with ``CONTROL_ERROR``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from daemons.arm.ports import PeerRecord, PeerView
from daemons.states import State
from shm_ring.node import RingNode
from shm_ring.record import ArmState, Health, Phase

Vector = npt.NDArray[np.float64]

_PHASES = {
    State.STARTUP: Phase.STARTUP, State.RAIL_HOMING: Phase.RAIL_HOMING, State.APPROACH: Phase.TO_GRASP,
    State.WAIT_TRIGGER: Phase.WAIT_TRIGGER, State.COOPERATIVE: Phase.COOPERATIVE, State.HOLD: Phase.HOLD,
    State.STOPPING: Phase.STOPPING, State.SAFE_HOLD: Phase.HOLD, State.IDLE: Phase.IDLE,
    State.FAULT: Phase.FAULT,
}
_STATES = {p: s for s, p in _PHASES.items() if s != State.SAFE_HOLD}


def _pose(pos: tuple[float, ...], quat: tuple[float, ...]) -> tuple[float, ...]:
    """Position and (w, x, y, z) quaternion → 4x4 row-major."""
    w, x, y, z = quat
    out = np.eye(4)
    out[:3, :3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    out[:3, 3] = pos
    return tuple(out.ravel())


def _split(pose16: tuple[float, ...]) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    m = np.array(pose16).reshape(4, 4)
    q = pin.Quaternion(m[:3, :3])
    return (float(m[0, 3]), float(m[1, 3]), float(m[2, 3])), (float(q.w), float(q.x), float(q.y), float(q.z))


class NodeRing:
    """This arm's ring node, seen through the daemon's port."""

    def __init__(self, node: RingNode, *, peer_id: int, peer_side: str, period_s: float) -> None:
        self.node, self.peer_id, self.peer_side, self.period_s = node, peer_id, peer_side, period_s

    def _cycle(self, t: float) -> int:
        return max(0, round(t / self.period_s))

    async def publish(self, record: PeerRecord) -> None:
        cycle = self._cycle(record.t) if record.k >= 0 else (self.node.cycle or 0)
        obj_pos, obj_quat = _split(record.object)
        tool_pos, tool_quat = _split(record.tool)
        health = Health.OK
        if record.state == State.SAFE_HOLD:
            health |= Health.SAFE_HOLD | Health.PEER_LOST
        if not record.healthy:
            health |= Health.CONTROL_ERROR
        state = ArmState(_PHASES[record.state], health, obj_pos, obj_quat,
                         tuple(float(v) for v in record.twist), tool_pos, tool_quat)  # type: ignore[arg-type]
        if self.node.cycle is None:
            self.node.publish(cycle, state)
        if record.trigger_at is not None and self.node.trigger is None:
            self.node.arm_trigger(self._cycle(record.trigger_at))
        self.node.publish(max(cycle, self.node.cycle or 0), state)

    def peer(self) -> PeerView | None:
        view = self.node.slot(self.peer_id)
        rec = view.record
        if rec is None or view.age_s is None:
            return None
        s = rec.state
        held = s.phase == Phase.HOLD and bool(s.health & Health.SAFE_HOLD)
        state = State.SAFE_HOLD if held else _STATES[s.phase]
        trig = self.node.trigger
        trigger_at = None if trig is None or trig.cycle is None else trig.cycle * self.period_s
        healthy = not (s.health & Health.CONTROL_ERROR) and s.phase != Phase.FAULT and view.alive is not False
        age = view.age_s if view.alive is not False else float("inf")
        return PeerView(PeerRecord(self.peer_side, rec.cycle, rec.timestamp, state,
                                   _pose(s.tool_pos, s.tool_quat), _pose(s.object_pos, s.object_quat),
                                   trigger_at, healthy, "", tuple(s.object_twist)), age)
