"""A ring node: this arm's slot, every peer's latest record, liveliness and the shared trigger.

Use once per control cycle (ARCHITECTURE "One control cycle", step 4)::

    async with RingNode(cfg, backend, clock) as ring:
        await ring.wait_for_peers(timeout=10.0)
        while running:
            ring.publish(cycle, SharedState(...))      # write own slot (adopts peers' triggers)
            peer = ring.require(1)                  # newest record; PeerError if stale/dead
            if ring.fired(cycle): ...               # the A.3 trigger took effect this cycle

Threading. The node is used from the event-loop thread, with one exception that exists for
latency: :meth:`RingNode.on_record` may be called on the transport's receive thread, where it
decodes the record and stores it into the peer's slot at once (:mod:`shm_ring.receive`), so
the control cycle's poll (:meth:`slot`/:meth:`require`) reads it without waiting for the loop;
counters, listeners, offset samples, loss checks and waiters follow on the loop thread.

Staleness is measured on this node's clock from a record's *arrival*: the moment it was stored
in the slot, readable. The writer's ``timestamp`` is carried for the reader's information
(write->visible latency when both share a clock, as on one host). A record counts as new only
with a higher ``seq`` of the same ``incarnation``; a new incarnation means the peer restarted.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
from collections.abc import Callable, Mapping
from types import TracebackType

from shm_ring import trigger as trig
from shm_ring.backend import RingBackend
from shm_ring.config import RingConfig
from shm_ring.receive import Outcome, Receiver, Rx
from shm_ring.record import RingRecord, SharedState, TriggerWire, encode
from shm_ring.slots import PeerLoss, RingStats, Slot, SlotView
from wamcell.clock import Clock
from wamcell.errors import LinkError, LinkTimeout, PeerError, ProtocolError


class RingNode:
    """One node of the replicated memory (see module doc).

    Loop thread only, except :meth:`on_record`, which any thread may call (module doc).
    """

    def __init__(self, config: RingConfig, backend: RingBackend, clock: Clock,
                 *, incarnation: int | None = None) -> None:
        self.config = config
        self.clock = clock
        self.stats = RingStats()
        self.incarnation = secrets.randbits(32) if incarnation is None else incarnation
        self._backend = backend
        self._slots = {n: Slot(n, trig.CycleOffset(config.offset_window)) for n in config.peers}
        self._seq = 0
        self._cycle: int | None = None
        self._published_at: float | None = None
        self._state = SharedState()
        self._trigger: trig.Trigger | None = None
        self._conflict: ProtocolError | None = None
        self._losses: list[PeerLoss] = []
        self._changed = asyncio.Event()
        self._watchdog: asyncio.Task[None] | None = None
        self._open = False
        #: The transport error of the last failed heartbeat, if any.
        self.last_heartbeat_error: LinkError | None = None
        self._listeners: list[Callable[[RingRecord, float], None]] = []
        self._receiver = Receiver(self.node_id, self._slots, clock, self._settle,
                                  restart_gap_s=config.stale_after_s)

    # -- lifecycle ---------------------------------------------------------------------------

    @property
    def node_id(self) -> int:
        return self.config.node_id

    async def open(self) -> None:
        """Join the ring and start the staleness watchdog (and heartbeat)."""
        loop = asyncio.get_running_loop()
        self._receiver.bind(loop)
        await self._backend.open(self.node_id, self)
        self._open = True
        self._watchdog = loop.create_task(self._watch(), name="ring-watchdog")

    async def close(self) -> None:
        """Leave the ring; peers see this node's liveliness drop. Idempotent."""
        self._open = False
        self._receiver.unbind()
        if self._watchdog is not None:
            self._watchdog.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._watchdog
            self._watchdog = None
        await self._backend.close()

    async def __aenter__(self) -> RingNode:
        await self.open()
        return self

    async def __aexit__(self, et: type[BaseException] | None, e: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.close()

    # -- writing -----------------------------------------------------------------------------

    def publish(self, cycle: int, state: SharedState) -> RingRecord:
        """Write this node's slot for control cycle ``cycle`` (non-decreasing, >= 0).

        First adopts any newer trigger seen in peers' records, so the record written already
        carries (acknowledges) it. Returns the record sent. Raises ``ProtocolError`` for a
        cycle going backwards or a state the layout cannot carry, ``LinkError`` from the
        transport; on error the slot keeps its previous value.
        """
        if self._cycle is not None and cycle < self._cycle:
            raise ProtocolError(f"ring publish: cycle {cycle} after cycle {self._cycle}")
        now = self.clock.now()
        if self._cycle is None or cycle > self._cycle:
            self._sample_offsets(cycle, now)
        self._adopt_triggers(cycle)
        record = self._send(cycle, state, now, heartbeat=False)
        self._cycle, self._published_at, self._state = cycle, now, state
        return record

    def arm_trigger(self, at_cycle: int) -> trig.Trigger:
        """Arm the shared trigger to take effect at this node's cycle ``at_cycle``.

        Carried by the next :meth:`publish`. Choose ``at_cycle`` ahead by more than the worst
        one-way latency in cycles; :meth:`trigger_acknowledged` tells when every peer holds it.
        Raises ``ProtocolError`` before the first publish or if ``at_cycle`` is not ahead.
        """
        if self._cycle is None:
            raise ProtocolError("arm_trigger before the first publish: no current cycle")
        self._trigger = trig.arm(self._trigger, self.node_id, at_cycle, self._cycle)
        return self._trigger

    def disarm_trigger(self) -> trig.Trigger:
        """Cancel the armed trigger on every node (carried by the next publish)."""
        self._trigger = trig.disarm(self._trigger, self.node_id)
        return self._trigger

    # -- reading -----------------------------------------------------------------------------

    @property
    def cycle(self) -> int | None:
        """The cycle of this node's last publish."""
        return self._cycle

    @property
    def trigger(self) -> trig.Trigger | None:
        """The trigger this node holds, in its own cycle numbering."""
        return self._trigger

    def fired(self, cycle: int | None = None) -> bool:
        """Whether the trigger has taken effect at ``cycle`` (default: the last published)."""
        return trig.fired(self._trigger, self._current(cycle))

    def trajectory_index(self, n_points: int, cycle: int | None = None) -> int | None:
        """Index into the triggered trajectory (A.3 ramp), ``None`` before the trigger."""
        return trig.trajectory_index(self._trigger, self._current(cycle), n_points)

    def trigger_acknowledged(self) -> bool:
        """Whether every peer's newest record carries the trigger this node holds."""
        if self._trigger is None:
            return False
        key = self._trigger.key
        return all((r := s.record) is not None and (r.trigger.trigger_id, r.trigger.origin) == key
                   for s in self._slots.values())

    def cycle_offset(self, node_id: int) -> float | None:
        """Estimated cycles by which ``node_id``'s counter is ahead of this node's.

        Symmetric (latency cancelled) once the peer's records report its estimate of us.
        """
        s = self._slot(node_id)
        rec = s.record
        theirs = None if rec is None else dict(rec.offsets).get(self.node_id)
        return trig.symmetric_offset(s.offset.value, theirs)

    def slot(self, node_id: int) -> SlotView:
        """The peer slot ``node_id`` as of now."""
        s = self._slot(node_id)
        latest = s.latest  # one read: record, arrival time and error belong together
        now = self.clock.now()
        age = None if latest.received_at is None else now - latest.received_at
        stale = age is None or age > self.config.stale_after_s
        return SlotView(node_id, latest.record, latest.received_at, age, stale, s.alive, latest.error)

    def checked_slot(self, node_id: int) -> SlotView:
        """:meth:`slot` after the checks of :meth:`require` that no view answers: raises
        ``ProtocolError`` if another node writes this node's own slot or the newest arrival on
        ``node_id`` was malformed. A peer never seen, stale or gone is the view's to say (one
        view: a caller that wants both need not build a second)."""
        if self._conflict is not None:
            raise self._conflict
        view = self.slot(node_id)
        if view.error is not None:
            raise view.error
        return view

    def require(self, node_id: int) -> RingRecord:
        """The newest record of peer ``node_id``, fit to cooperate on.

        Raises ``PeerError`` if the peer was never seen, is stale or gone, and
        ``ProtocolError`` if its newest arrival was malformed or another node writes this
        node's own slot.
        """
        view = self.checked_slot(node_id)
        if view.record is None:
            raise PeerError(f"ring: no record from node {node_id} yet")
        if view.lost:
            raise PeerError(self._loss_reason(view))
        return view.record

    def require_all(self) -> Mapping[int, RingRecord]:
        """:meth:`require` for every peer, by node id."""
        return {n: self.require(n) for n in self.config.peers}

    def add_listener(self, listener: Callable[[RingRecord, float], None]) -> None:
        """Call ``listener(record, received_at)`` for every new peer record (telemetry, benchmarks)."""
        self._listeners.append(listener)

    @property
    def losses(self) -> tuple[PeerLoss, ...]:
        """Every peer loss reported so far, oldest first."""
        return tuple(self._losses)

    # -- waiting -----------------------------------------------------------------------------

    async def wait_until(self, predicate: Callable[[], bool], timeout: float) -> None:
        """Return once ``predicate()`` holds, re-checked on every arrival or watchdog tick.

        Raises ``LinkTimeout`` after ``timeout`` s (the loop's time: virtual in simulation).
        """
        try:
            async with asyncio.timeout(timeout):
                while not predicate():
                    event = self._changed
                    await event.wait()
        except TimeoutError:
            raise LinkTimeout(f"ring: condition not met within {timeout} s") from None

    async def wait_for_peers(self, timeout: float) -> None:
        """Wait until every peer has a fresh record; ``PeerError`` names the missing ones."""
        def ready() -> bool:
            return all(not self.slot(n).stale for n in self.config.peers)
        try:
            await self.wait_until(ready, timeout)
        except LinkTimeout:
            missing = [n for n in self.config.peers if self.slot(n).stale]
            raise PeerError(f"ring: no fresh record from node(s) {missing} within {timeout} s") from None

    async def wait_record(self, node_id: int, after_seq: int, timeout: float) -> RingRecord:
        """The first record of ``node_id`` with ``seq > after_seq`` (``LinkTimeout`` if none)."""
        s = self._slot(node_id)
        found: list[RingRecord] = []

        def newer() -> bool:
            rec = s.record
            if rec is not None and rec.seq > after_seq:
                found.append(rec)
                return True
            return False

        await self.wait_until(newer, timeout)
        return found[-1]

    async def wait_peer_lost(self, timeout: float, node_id: int | None = None) -> PeerLoss:
        """The loss of a peer (``node_id``, or any) that is lost now; waits for one if none is.

        A peer counts as lost from the moment it was reported (it was fresh, then went stale
        or away) until it is fresh again. Raises ``LinkTimeout`` if none within ``timeout``.
        """
        def current() -> PeerLoss | None:
            for loss in reversed(self._losses):
                if (node_id is None or loss.node_id == node_id) and not self._slots[loss.node_id].was_fresh:
                    return loss
            return None

        await self.wait_until(lambda: current() is not None, timeout)
        loss = current()
        assert loss is not None
        return loss

    # -- RingSink ----------------------------------------------------------------------------

    def on_record(self, node_id: int, data: bytes, via_shm: bool) -> None:
        """Bytes arrived on slot ``node_id``: decoded and stored now, settled on the loop.

        May run on the transport's receive thread (module doc, "Threading"): the record is
        readable from the slot when this returns; counters and listeners follow on the loop.
        """
        self._receiver.on_record(node_id, data, via_shm)

    def _settle(self, node_id: int, via_shm: bool, outcome: Outcome) -> None:
        """The loop-thread half of :meth:`on_record`: counters, listeners, losses, waiters."""
        if not self._open:
            return
        st = self.stats
        st.received += 1
        st.received_shm += via_shm
        kind = outcome.kind
        if kind is Rx.MALFORMED:
            st.malformed += 1
        elif kind is Rx.OWN_SLOT:
            self._conflict = ProtocolError(f"ring: another node writes this node's slot {node_id}")
        elif kind is Rx.FOREIGN:
            st.foreign += 1
        elif kind is Rx.IMPOSTOR:
            st.impostors += 1
        elif kind is Rx.DUPLICATE:
            st.duplicates += 1
        else:
            self._stored(self._slots[node_id], outcome)
        self._notify()

    def on_liveliness(self, node_id: int, alive: bool) -> None:
        if not self._open or node_id not in self._slots:
            return
        self._slots[node_id].alive = alive
        if not alive:
            self._slots[node_id].dropped = True
        self._check_losses()
        self._notify()

    # -- internals ---------------------------------------------------------------------------

    def _slot(self, node_id: int) -> Slot:
        try:
            return self._slots[node_id]
        except KeyError:
            raise ProtocolError(f"ring: node {node_id} is not a peer of node {self.node_id} "
                                f"(peers {list(self._slots)})") from None

    def _current(self, cycle: int | None) -> int:
        if cycle is not None:
            return cycle
        if self._cycle is None:
            raise ProtocolError("ring: no cycle published yet")
        return self._cycle

    def _stored(self, s: Slot, outcome: Outcome) -> None:
        record, received_at = outcome.record, outcome.received_at
        assert record is not None
        if outcome.kind is Rx.RESTART:
            self.stats.restarts += 1
            s.offset.reset()
            s.pending.clear()
        else:
            self.stats.missed += outcome.gap
        if not record.heartbeat:
            s.pending.append((record.cycle, received_at))
        for listener in self._listeners:
            listener(record, received_at)
        self._check_losses()

    def _sample_offsets(self, cycle: int, now: float) -> None:
        """Offset samples for records received since the last publish (see trigger.CycleOffset).

        This node's continuous cycle at a record's arrival ``t`` is ``cycle - (now - t)/P``.
        """
        period = self.config.period_s
        for s in self._slots.values():
            while s.pending:
                peer_cycle, t = s.pending.popleft()
                s.offset.add(peer_cycle - (cycle - (now - t) / period))

    def _adopt_triggers(self, cycle: int) -> None:
        for s in self._slots.values():
            offset = self.cycle_offset(s.node_id)
            rec = s.record
            if rec is None or offset is None:
                continue
            adopted = trig.adopt(self._trigger, rec.trigger, offset, cycle)
            if adopted is not self._trigger and adopted is not None and adopted.late_cycles:
                self.stats.late_triggers += 1
            self._trigger = adopted

    def _send(self, cycle: int, state: SharedState, now: float, *, heartbeat: bool) -> RingRecord:
        wire = self._trigger.wire() if self._trigger is not None else TriggerWire()
        offsets = tuple((n, v) for n, s in sorted(self._slots.items()) if (v := s.offset.value) is not None)
        record = RingRecord(self.node_id, self.incarnation, self._seq + 1, cycle, now, wire, state,
                            heartbeat, offsets)
        data = encode(record)
        self._backend.publish(data)
        self._seq += 1
        self.stats.published += 1
        self.stats.heartbeats += heartbeat
        return record

    def _check_losses(self) -> None:
        now = self.clock.now()
        for n, s in self._slots.items():
            view = self.slot(n)
            if view.record is not None and not view.lost:
                s.was_fresh = True
            elif s.was_fresh and view.lost:
                s.was_fresh = False
                self._losses.append(PeerLoss(n, now, self._loss_reason(view)))
                self._notify()

    def _loss_reason(self, view: SlotView) -> str:
        if view.alive is False:
            return f"ring: node {view.node_id} is gone (liveliness dropped: session closed or lease expired)"
        return (f"ring: node {view.node_id} is stale (last record {view.age_s:.4f} s ago, "
                f"limit {self.config.stale_after_s} s)")

    def _notify(self) -> None:
        self._changed.set()
        self._changed = asyncio.Event()

    async def _watch(self) -> None:
        """Report stale peers within ``watch_period_s``; send heartbeats while not cycling."""
        cfg = self.config
        while True:
            await asyncio.sleep(cfg.watch_period_s)
            self._check_losses()
            self._notify()
            now = self.clock.now()
            idle = self._published_at is None or now - self._published_at >= cfg.heartbeat_s
            if cfg.heartbeat_s > 0 and idle:
                self._published_at = now
                try:
                    self._send(self._cycle or 0, self._state, now, heartbeat=True)
                except LinkError as e:  # the owner's next publish() raises it for real
                    self.last_heartbeat_error = e
