"""The daemon's :class:`~daemons.arm.ports.Ring` port on a :class:`shm_ring.RingNode`.

One adapter for both shm_ring transports: zenoh (two processes, one host or two) and the
in-memory ring on simulated time (``shm_ring.MemoryRing``, the deterministic runner). The
daemon's :class:`~daemons.arm.ports.PeerRecord` is mapped onto shm_ring's fixed-layout record:

=================  =====================================================================
PeerRecord         shm_ring ``RingRecord``
=================  =====================================================================
``k``              ``cycle`` (the daemon's release-point number; a fault record's ``k = -1``
                   is sent as the last cycle published, as the ring's cycles never go back)
``t``              ``timestamp`` -- the writer's clock at the write (not its release time);
                   on one host both daemons share ``time.monotonic``, across hosts it is the
                   writer's own clock, for information only
``state``          ``phase``: the same :class:`wamcell.states.State` on the wire as in the
                   daemon (SAFE_HOLD also sets the ``Health.SAFE_HOLD`` bit)
``healthy``        ``health`` has none of :data:`FAULT_BITS`; an unhealthy daemon sets
                   ``Health.CONTROL_ERROR``. The ``reason`` text does not travel (a fixed
                   record has no room for text; the writer logs it): the reader gets the names
                   of the health bits instead
``tool``/``object``  ``tool_pos``/``tool_quat`` and ``object_pos``/``object_quat``: 4x4 matrix
                   <-> position + unit quaternion (w, x, y, z) (:func:`matrix_to_pose`)
``twist``          ``object_twist``
``trigger_at``     the ring's cycle-based trigger, see below
=================  =====================================================================

**The trigger.** The arm daemon raises its trigger as a *time* on its own release grid
(``t + TRIGGER_LEAD_CYCLES·T``); shm_ring's trigger is a *cycle* in the writer's numbering,
adopted by every peer into its own numbering with the measured, latency-cancelled cycle offset
(:mod:`shm_ring.trigger`). Writing: a new ``trigger_at`` in the leader's record arms the ring's
trigger at cycle ``k + round((trigger_at - t) / T)``. Reading: the trigger this node holds (or,
before it has adopted it, the peer's converted with the current offset estimate) becomes the
time of that cycle on *this* node's release grid, ``t_k + (c - k)·T`` from its own last publish,
less ``TRIGGER_EPS`` of T so that the release point of cycle ``c`` compares ``>=`` despite float
rounding. So both arms start the cooperative trajectory in the cycle whose release points are
nearest -- exactly the same cycle and instant in lockstep on simulated time -- and a trigger
time never has to mean the same thing on two clocks. A raised trigger stays raised: the
daemon never withdraws it (its fault record carries none; that is not a withdrawal).

**Freshness.** ``PeerView.age_s`` is the time since the peer's last *cycling* record arrived
(this node's clock); the ring's heartbeats (repeats while a writer is not cycling) do not count,
so a peer whose control loop has stopped goes stale although its process lives on. Before the
peer's first cycle -- it is still homing its rail or starting its pucks -- a peer whose node is
up (liveliness) has age 0 and state STARTUP, so an arm waiting at its grasp pose keeps waiting
for it instead of giving up; without liveliness its heartbeats' age is used. A peer whose
liveliness dropped (process gone, lease expired) has age ``inf``. A malformed or incompatible
record, or another node writing this node's slot, raises :class:`~wamcell.errors.ProtocolError`
(the daemon goes safe).
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Sequence
from types import TracebackType

import numpy as np

from daemons.arm.ports import PeerRecord, PeerView, Vector
from daemons.loop import Running, Samples
from shm_ring import Health, MemoryRing, RingConfig, RingNode, RingRecord, SharedState, make_node
from shm_ring.record import NO_CYCLE
from shm_ring.trigger import to_local
from wamcell.clock import Clock
from wamcell.errors import ConfigError, ProtocolError
from wamcell.states import State

#: health bits that make a peer unhealthy (the others -- OVERRUN, PEER_LOST, SAFE_HOLD -- inform)
FAULT_BITS = Health.ESTOP | Health.PUCK_FAULT | Health.RAIL_FAULT | Health.BUS_ERROR | Health.CONTROL_ERROR
_FAULT_MASK = int(FAULT_BITS)
#: the bit an unhealthy daemon sets (its PeerRecord says only ``healthy=False``)
UNHEALTHY = Health.CONTROL_ERROR
#: a trigger time is placed this fraction of a period before its release point
TRIGGER_EPS = 1e-6


def wire_health(state: State, healthy: bool) -> Health:
    """The health bits that go with ``state``: SAFE_HOLD also says so in its bit (for ring
    tools that read only the bits); an unhealthy daemon sets :data:`UNHEALTHY`."""
    bits = Health.SAFE_HOLD if state == State.SAFE_HOLD else Health.OK
    return bits if healthy else bits | UNHEALTHY


def matrix_to_pose(m: Vector) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """A homogeneous transform (4, 4) -> position and unit quaternion (w, x, y, z), w >= 0
    (Shepperd's method: the largest of the four squares first, so no division by ~0)."""
    rows = m.tolist() if m.dtype == np.float64 and m.shape == (4, 4) else None
    if rows is not None:  # the same arithmetic on plain floats (one conversion, no numpy scalars)
        with contextlib.suppress(ZeroDivisionError):
            fast = _matrix_to_pose_floats(rows)
            if fast is not None:
                return fast
    return _matrix_to_pose_array(m)


def flat_to_pose(flat: Sequence[float]
                 ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """:func:`matrix_to_pose` of a 4x4 row-major transform given as its 16 values (a
    :class:`PeerRecord`'s ``tool`` and ``object``): the same numbers. Plain floats (the
    daemon's ``tolist()``) go to the float path as they are, without an array and its rows."""
    if len(flat) == 16 and all(type(v) is float for v in flat):
        with contextlib.suppress(ZeroDivisionError):
            fast = _matrix_to_pose_floats((flat[0:4], flat[4:8], flat[8:12]))
            if fast is not None:
                return fast
    return matrix_to_pose(np.asarray(flat, dtype=np.float64).reshape(4, 4))


def _matrix_to_pose_floats(m: Sequence[Sequence[float]]
                           ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]] | None:
    """:func:`_matrix_to_pose_array` on the rows of a float64 (4, 4), bit for bit (IEEE
    doubles either way); None where the two could differ (a NaN on the diagonal: argmax)."""
    (r00, r01, r02, x0), (r10, r11, r12, x1), (r20, r21, r22, x2) = m[0], m[1], m[2]
    tr = r00 + r11 + r22
    if math.isnan(tr):
        return None
    diag = (tr, r00, r11, r22)
    i = diag.index(max(diag))  # the first largest, as np.argmax
    if i == 0:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    elif i == 1:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        q = ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    elif i == 2:
        s = 2.0 * math.sqrt(max(1.0 - r00 + r11 - r22, 0.0))
        q = ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 - r00 - r11 + r22, 0.0))
        q = ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)
    q0, q1, q2, q3 = q
    n = math.sqrt(sum((q0 * q0, q1 * q1, q2 * q2, q3 * q3)))  # sum's own order, as the array form
    sign = -1.0 if q0 < 0 else 1.0
    return (x0, x1, x2), (sign * q0 / n, sign * q1 / n, sign * q2 / n, sign * q3 / n)


def _matrix_to_pose_array(m: Vector) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    r = m[:3, :3]
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    diag = (tr, r[0, 0], r[1, 1], r[2, 2])
    i = int(np.argmax(diag))
    if i == 0:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif i == 1:
        s = 2.0 * math.sqrt(max(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0))
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif i == 2:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0))
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0))
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    n = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[0] < 0 else 1.0
    w, x, y, z = (float(sign * c / n) for c in q)
    return (float(m[0, 3]), float(m[1, 3]), float(m[2, 3])), (w, x, y, z)


def pose_to_matrix(pos: tuple[float, ...], quat: tuple[float, ...]) -> Vector:
    """Position and quaternion (w, x, y, z; normalised here) -> a homogeneous transform (4, 4)."""
    w, x, y, z = quat
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0:
        raise ProtocolError(f"ring record: zero quaternion {quat!r}")
    w, x, y, z = w / n, x / n, y / n, z / n
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = pos
    return m


def _flat(pos: tuple[float, ...], quat: tuple[float, ...]) -> tuple[float, ...]:
    """``pose_to_matrix(pos, quat).ravel()`` as floats: the same numbers, without the array."""
    w, x, y, z = quat
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0:
        raise ProtocolError(f"ring record: zero quaternion {quat!r}")
    w, x, y, z = w / n, x / n, y / n, z / n
    px, py, pz = (float(v) for v in pos)
    return (float(1 - 2 * (y * y + z * z)), float(2 * (x * y - w * z)), float(2 * (x * z + w * y)), px,
            float(2 * (x * y + w * z)), float(1 - 2 * (x * x + z * z)), float(2 * (y * z - w * x)), py,
            float(2 * (x * z - w * y)), float(2 * (y * z + w * x)), float(1 - 2 * (x * x + y * y)), pz,
            0.0, 0.0, 0.0, 1.0)


class ShmRingPort:
    """This arm's node of the replicated memory: the ``Ring`` port on ``node`` (see module doc).

    ``peer_id`` is the peer's node id, ``period_s`` this arm's control period (the daemon's and
    the ring's). Open it before the daemon runs (``async with``): it opens and closes ``node``.
    """

    def __init__(self, node: RingNode, *, side: str, peer_side: str, peer_id: int, period_s: float,
                 log: logging.Logger | None = None) -> None:
        if peer_id not in node.config.peers:
            raise ProtocolError(f"ring: node {peer_id} is not a peer of node {node.node_id} "
                                f"(peers {list(node.config.peers)})")
        self.node, self.side, self.peer_side, self.peer_id = node, side, peer_side, peer_id
        self.period_s = float(period_s)
        self.log = log or logging.getLogger(f"wamcell.arm.{side}.ring")
        #: write->visible latency of cycling peer records, s (meaningful on one host: shared clock)
        self.latency = Running()
        self.latency_samples = Samples()  #: the same, for percentiles
        self._armed_at: float | None = None
        self._last: tuple[int, float] | None = None   # own last (cycle, release time)
        self._live_at: float | None = None           # arrival of the peer's last cycling record
        self._cache: tuple[int, int, PeerRecord] | None = None
        node.add_listener(self._on_peer_record)

    async def open(self) -> None:
        await self.node.open()

    async def aclose(self) -> None:
        await self.node.close()

    async def __aenter__(self) -> ShmRingPort:
        await self.open()
        return self

    async def __aexit__(self, et: type[BaseException] | None, e: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.aclose()

    async def wait_peer(self, timeout: float) -> None:
        """Until the peer's node is up (any record, heartbeats included); ``PeerError`` if not
        within ``timeout`` s. A start barrier, so neither arm waits at its grasp pose for a
        peer that has not started at all."""
        await self.node.wait_for_peers(timeout)

    # -- writing
    async def publish(self, record: PeerRecord) -> None:
        last = self.node.cycle
        cycle = record.k if last is None else max(record.k, last)
        cycle = max(cycle, 0)
        if record.trigger_at is not None and record.trigger_at != self._armed_at and last is not None:
            at = cycle + round((record.trigger_at - record.t) / self.period_s)
            self.node.arm_trigger(max(at, last + 1))
            self._armed_at = record.trigger_at
        phase, health = record.state, wire_health(record.state, record.healthy)
        tool_pos, tool_quat = flat_to_pose(record.tool)
        obj_pos, obj_quat = flat_to_pose(record.object)
        twist = tuple(map(float, record.twist))
        self.node.publish(cycle, SharedState(phase, health, obj_pos, obj_quat, twist,  # type: ignore[arg-type]
                                          tool_pos, tool_quat))
        if record.k >= 0:
            self._last = (record.k, record.t)

    # -- reading
    def _on_peer_record(self, record: RingRecord, received_at: float) -> None:
        if record.node_id == self.peer_id and not record.heartbeat:
            self._live_at = received_at
            self.latency.add(received_at - record.timestamp)
            self.latency_samples.add(received_at - record.timestamp)

    def peer(self) -> PeerView | None:
        # ProtocolError (malformed, our slot taken) propagates; never seen, stale or gone (what
        # require raises PeerError for) is answered by the age below
        view = self.node.checked_slot(self.peer_id)
        rec = view.record
        if rec is None or view.received_at is None:
            return None
        if view.alive is False:
            age = math.inf
        elif self._live_at is not None:
            age = self.node.clock.now() - self._live_at
        elif view.alive:
            age = 0.0  # not cycling yet, but its node is up: starting (rail homing, pucks)
        else:  # a transport without liveliness: its heartbeats
            age = self.node.clock.now() - view.received_at
        return PeerView(self._convert(rec), age)

    def _convert(self, rec: RingRecord) -> PeerRecord:
        trigger_at = self._trigger_time(rec)
        if self._cache is not None and self._cache[:2] == (rec.incarnation, rec.seq) \
                and self._cache[2].trigger_at == trigger_at:
            return self._cache[2]
        s = rec.state
        healthy = not (int(s.health) & _FAULT_MASK)  # the int bits: no Flag built per record
        reason = "" if healthy else f"peer reports {(s.health & FAULT_BITS)!r}"
        out = PeerRecord(self.peer_side, rec.cycle, rec.timestamp, s.phase,
                         _flat(s.tool_pos, s.tool_quat), _flat(s.object_pos, s.object_quat),
                         trigger_at, healthy=healthy, reason=reason, twist=tuple(s.object_twist))
        self._cache = (rec.incarnation, rec.seq, out)
        return out

    def _trigger_time(self, rec: RingRecord) -> float | None:
        """The peer's trigger as a time on this node's release grid (see module doc)."""
        wire = rec.trigger
        if wire.trigger_id == 0 or self._last is None:
            return None
        held = self.node.trigger
        if held is not None and held.key == (wire.trigger_id, wire.origin):
            local = held.cycle
        elif wire.cycle == NO_CYCLE:
            local = None
        else:
            offset = self.node.cycle_offset(self.peer_id)
            local = None if offset is None else to_local(wire.cycle, offset)
        if local is None:
            return None
        k, t = self._last
        return t + (local - k - TRIGGER_EPS) * self.period_s


def make_ring_port(config: RingConfig, clock: Clock, *, side: str, peer_side: str,
                   memory: MemoryRing | None = None) -> ShmRingPort:
    """The port for ring node ``config`` of a two-arm ring (zenoh, or ``memory`` on simulated
    time); the control period is ``config.period_s``. Not yet open."""
    if len(config.peers) != 1:
        raise ConfigError(f"ring.nodes = {list(config.nodes)}: an arm's ring has exactly two nodes",
                          key="ring.nodes", value=list(config.nodes), expected="two node ids")
    return ShmRingPort(make_node(config, clock, memory=memory), side=side, peer_side=peer_side,
                       peer_id=config.peers[0], period_s=config.period_s)
