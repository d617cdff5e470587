"""One emulated WAM CAN bus: the pucks, their plant, the wire model and the faults.

:class:`WamBusEmulator` sits on any :class:`~wamcell.links.base.CanLink` (a MemoryBus node,
a socketcand server's in-process attachment, a python-can link) and any
:class:`~wamcell.clock.Clock`. Host frames are decoded once with the shared codec
(:func:`wamcell.protocols.puck.parse_host_frame`) and handed to every puck that listens to
the destination (its id, or a group in GRPA/B/C). Replies pass through the fault set, then
the wire model, then a single sender (a task; on an immediate in-memory link, loop callbacks
at the same instants, :meth:`WamBusEmulator._emit_due`); the emulator's own frames are also
"heard" by its own pucks (the safety puck overhears the position replies, as on a real bus).

Malformed host frames are ignored and counted (``stats["bad_frames"]``): a puck's firmware
discards what it cannot parse; nothing on the bus can crash the emulator.

Physics: the arm is a :class:`emulators.physics.JointPlant`. If the emulator owns it (the
default stand-in :class:`~emulators.wam_puck.plant.InertiaPlant`), it advances it lazily to
the current time in ``physics_dt_s`` sub-steps whenever a frame arrives or is sent, so a run
on simulated time is deterministic; an external plant is stepped by its owner.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
from collections import deque
from collections.abc import Callable, Coroutine, Mapping
from typing import Any

import numpy as np

from emulators.physics import JointPlant
from emulators.wam_puck.arm import ArmModel
from emulators.wam_puck.config import BusConfig, FaultConfig
from emulators.wam_puck.faults import FaultSet
from emulators.wam_puck.ftsensor import ForceTorqueSensor, Wrench
from emulators.wam_puck.motor import MotorPuck
from emulators.wam_puck.plant import InertiaPlant
from emulators.wam_puck.puck import Puck
from emulators.wam_puck.safety import SafetyPuck
from emulators.wam_puck.store import PropertyStore, hand_defaults, motor_defaults
from emulators.wam_puck.timing import WireModel
from wamcell.clock import Clock, SimClock
from wamcell.config import from_mapping
from wamcell.errors import ConfigError, LinkError, ProtocolError
from wamcell.links.base import CallbackLink, CanLink, ImmediateLink
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import GetRequest, SetRequest, TorqueCommand, make_set, parse_host_frame
from wamcell.protocols.puck.ids import DEST_MASK, FROM_MASK, GROUP_FLAG, NODE_ID_BITS, Group, Node
from wamcell.protocols.puck.messages import PROP_MASK
from wamcell.protocols.puck.properties import MOTOR
from wamcell.protocols.puck.states import SafetyMode
from wamcell.transmission import transmission

#: the codec's names for what the bus itself looks at (plain ints: they are read per frame)
_P = MOTOR.id_of("P")           #: GET P to group WAM starts a control cycle; packed replies are P
_MODE = MOTOR.id_of("MODE")     #: the safety puck's MODE broadcast
_WAM, _POSITIONS = int(Group.WAM), int(Group.MOTOR_POSITION)


def _wake(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


class WamBusEmulator:
    """The device side of one WAM bus. Start with :meth:`run` (returns when stopped)."""

    def __init__(self, cfg: BusConfig, link: CanLink, clock: Clock, *, plant: JointPlant | None = None,
                 own_plant: bool | None = None, log: Callable[[CanFrame], None] | None = None,
                 on_bus_off: Callable[[], Coroutine[Any, Any, None]] | None = None,
                 wrench: Wrench | None = None) -> None:
        self.cfg = cfg
        self.link = link
        self.clock = clock
        self.log = log
        self.on_bus_off = on_bus_off
        self.transmission = transmission(cfg.arm)
        self.plant: JointPlant = (
            plant if plant is not None else InertiaPlant(cfg.initial_q, cfg.inertia, cfg.damping))
        self.own_plant = (plant is None) if own_plant is None else own_plant
        self.arm = ArmModel(self.plant, self.transmission, own_plant=self.own_plant, dt=cfg.physics_dt_s)
        # the plant's time starts now, not at 0: a control command before run() (pendant,
        # place) advances the plant to clock.now(), which on a RealClock is the machine's
        # uptime -- hours of 1 kHz physics steps otherwise
        self.arm.t = clock.now()
        self.faults = FaultSet(cfg.seed)
        self.wire = WireModel(cfg.timing.bit_rate, stuffing=cfg.timing.stuffing,
                              latency=cfg.timing.reply_latency_s if cfg.timing.enabled else 0.0)
        self.stats: dict[str, int] = dict.fromkeys(
            ("host_frames", "bad_frames", "replies", "dropped", "duplicated", "corrupted", "delayed",
             "tx_lost", "bus_off_lost", "broadcasts"), 0)
        self._t0 = clock.now()
        self._heap: list[tuple[float, int, CanFrame]] = []
        self._seq = 0
        self._wakeup: asyncio.Future[None] | None = None
        #: on an immediate in-memory link, paced replies go out from loop callbacks (no sender
        #: task): the one pending pass (call_soon or the head's timer), and whether one runs
        self._paced_link: CallbackLink | None = None
        #: the link's send_nowait where it delivers at once (unpaced bursts), found in run()
        self._nowait: Callable[[CanFrame], None] | None = None
        self._next: asyncio.Handle | None = None
        self._next_soon = False
        self._emitting = False
        self._emit_error: LinkError | None = None
        #: host frames the listener heard, handled on the next loop turn (as the receiver
        #: task, woken by the first of them, would)
        self._heard_frames: deque[CanFrame] = deque()
        #: while the heard frames of one loop turn are handled, a torque change is noted
        #: (``_torques_due``) and applied once at the end of the batch (``_handle_heard``)
        self._batching = False
        self._torques_due = False
        self._handles: set[asyncio.TimerHandle] = set()
        self._tasks: list[asyncio.Task[None]] = []
        self._side_tasks: set[asyncio.Task[None]] = set()
        self._stopped = asyncio.Event()
        self._bus_off_reported = False
        self.devices: dict[int, Puck] = {}
        #: group → the devices in it, in device order (``_in_group``), and the
        #: ``PropertyStore.edits`` it was made at (GRPA/B/C live in the stores)
        self._groups: dict[int, tuple[Puck, ...]] = {}
        self._groups_at = -1
        self._build(wrench)

    # --- construction -------------------------------------------------------------------
    def _vers(self, node: int, default: int) -> int:
        return self.cfg.vers_overrides.get(str(node), default)

    def _build(self, wrench: Wrench | None) -> None:
        c = self.cfg
        self.motors = [
            MotorPuck(n, self, motor_defaults(n), axis=self.arm.axis(n - 1),
                      main_vers=self._vers(n, c.motor_vers), monitor_vers=c.monitor_vers,
                      wake_time_s=c.wake_time_s, brake=c.brake,
                      keep_position_on_reset=c.keep_position_on_estop)
            for n in range(1, 8)
        ]
        self.safety = SafetyPuck(self, c.safety, c.pendant, self._safety_changed, monitor_vers=c.monitor_vers)
        devices: list[Puck] = [*self.motors, self.safety]
        if c.ft:
            devices.append(ForceTorqueSensor(self, monitor_vers=c.monitor_vers, wake_time_s=c.wake_time_s,
                                             wrench=wrench))
        if c.hand:
            devices += [MotorPuck(n, self, hand_defaults(n), axis=None, main_vers=self._vers(n, c.motor_vers),
                                  monitor_vers=c.monitor_vers, wake_time_s=c.wake_time_s)
                        for n in range(11, 15)]
        self.devices = {d.node: d for d in devices}
        self.arm.motors = self.motors

    # --- BusContext ---------------------------------------------------------------------
    def now(self) -> float:
        return self.clock.now()

    def reading_time(self) -> float:
        """The time the arm's readings refer to (:meth:`ArmModel.reading_time`), s."""
        return self.arm.reading_time()

    def call_later(self, delay: float, fn: Callable[[], None]) -> None:
        loop = asyncio.get_running_loop()
        holder: list[asyncio.TimerHandle] = []

        def fire() -> None:
            self._handles.discard(holder[0])
            self.advance(self.now())
            fn()
            self._torques_changed()

        handle = loop.call_later(max(0.0, delay), fire)
        holder.append(handle)
        self._handles.add(handle)

    def fault(self, kind: str, node: int) -> FaultConfig | None:
        faults = self.faults
        return None if faults.empty else faults.active(kind, node, self.now())

    # --- physics (see ArmModel) --------------------------------------------------------------
    def motor_counts(self) -> np.ndarray:
        return self.arm.motor_counts()

    def motor_velocities(self) -> np.ndarray:
        return self.arm.motor_velocities()

    def advance(self, now: float) -> None:
        """Bring the owned plant up to ``now`` (:meth:`ArmModel.advance`)."""
        self.arm.advance(now)

    def _torques_changed(self) -> None:
        if self._batching:
            self._torques_due = True
            return
        self.arm.torques_changed()

    # --- running -----------------------------------------------------------------------------
    async def run(self) -> None:
        """Receive and answer until :meth:`stop` or the link closes."""
        if isinstance(self.clock, SimClock):  # the same reading without a loop lookup per call
            self.now = asyncio.get_running_loop().time  # type: ignore[method-assign]
        self._t0 = self.arm.t = self.now()
        for spec in self.cfg.faults:
            self.inject(spec, t0=self._t0)
        self.safety.power_up()
        self._torques_changed()
        link = self.link
        # capability checks once (a runtime Protocol's isinstance takes tens of µs)
        self._nowait = link.send_nowait if isinstance(link, ImmediateLink) and link.immediate else None
        if self.cfg.timing.pace and isinstance(link, CallbackLink) and link.immediate and link.listenable:
            # no tasks: host frames heard by a listener, replies sent from loop callbacks
            self._paced_link = link
            link.listen(self._heard, self._link_ended)
            if self._heap:
                self._kick()
        else:
            self._tasks = [asyncio.create_task(self._receiver(), name=f"{self.cfg.name}-rx"),
                           asyncio.create_task(self._sender(), name=f"{self.cfg.name}-tx")]
        if self.own_plant and self.cfg.physics_keep_up_s > 0:
            self._tasks.append(asyncio.create_task(self._keep_up(), name=f"{self.cfg.name}-physics"))
        try:
            await self._stopped.wait()
        finally:
            await self._shutdown()

    def stop(self) -> None:
        self._stopped.set()

    async def _shutdown(self) -> None:
        for h in self._handles:
            h.cancel()
        self._handles.clear()
        if self._paced_link is not None:
            self._paced_link.unlisten()
            self._paced_link = None
        self._heard_frames.clear()  # as frames left in a cancelled receiver's inbox
        if self._next is not None:
            self._next.cancel()
            self._next = None
        self._emit_error = None  # as a sender task's end goes with the task list below
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, LinkError):
                await t
        self._tasks = []

    async def _receiver(self) -> None:
        burst = not self.cfg.timing.pace
        try:
            async for frame in self.link:
                self.on_frame(frame)
                if burst and self._heap:
                    await self._send_now()
        except LinkError:
            pass
        finally:
            self._stopped.set()

    def _heard(self, frame: CanFrame) -> None:
        """A host frame delivered to the listened link: queued, and the first of a batch
        schedules their handling for the next loop turn -- the turn the receiver task's wake-up
        would take, at the same place in the loop's queue (so results stay bit-identical:
        handling them inside the sender's call changed the insertion)."""
        frames = self._heard_frames
        frames.append(frame)
        if len(frames) == 1:
            asyncio.get_running_loop().call_soon(self._handle_heard)

    def _handle_heard(self) -> None:
        """The frames heard since the last turn, in order; the motor torques they change are
        applied once, after the last: the frames of a turn share one simulated instant, at
        which the plant is stepped at most once (a port syncs to the instant's substep, then
        finds it done), so only the last torques of the instant act -- as when each frame set
        them (a cycle's two torque frames: one setting instead of two)."""
        frames = self._heard_frames
        self._batching = True
        try:
            while frames and self._paced_link is not None:
                self.on_frame(frames[0])
                frames.popleft()
        finally:
            self._batching = False
            if self._torques_due:
                self._torques_due = False
                self.arm.torques_changed()

    def _link_ended(self, exc: LinkError) -> None:
        """The listened link closed: queued frames are dropped and the run ends, as the
        receiver task's does on its next turn."""
        self._paced_link = None
        self._heard_frames.clear()
        asyncio.get_running_loop().call_soon(self._stopped.set)

    async def _keep_up(self) -> None:
        """Advance the owned plant between bus events (``physics_keep_up_s``); the fixed step
        grid makes the result independent of when this runs."""
        while True:
            await asyncio.sleep(self.cfg.physics_keep_up_s)  # a loop timer: no spinning
            self.advance(self.now())

    async def _wait(self, delay: float | None) -> None:
        """Until ``delay`` s pass or a frame is queued (loop timers: exact on simulated time,
        as coarse as the event loop on real time)."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        self._wakeup = fut
        handle = loop.call_later(delay, _wake, fut) if delay is not None else None
        try:
            await fut
        finally:
            self._wakeup = None
            if handle is not None:
                handle.cancel()

    async def _sender(self) -> None:
        while True:
            if not self._heap:
                await self._wait(None)
                continue
            due = self._heap[0][0]
            now = self.now()
            if self.cfg.timing.pace and due > now:
                await self._wait(due - now)
                continue  # re-read the heap: an earlier frame may have been queued
            _, _, frame = heapq.heappop(self._heap)
            if self.faults.active("bus_off", 0, self.now()) is not None:
                self.stats["bus_off_lost"] += 1
                continue
            self.advance(self.now())
            await self.link.send(frame)
            if self.log is not None:
                self.log(frame)
            self._overhear(frame)

    async def _send_now(self) -> None:
        """Unpaced: the replies a request made go out at once, from the receiving task, as one
        burst (no hop through the sender task; the wire model has still reckoned their times).
        On an immediate in-memory link (a served bus) each is delivered without a coroutine."""
        link, nowait = self.link, self._nowait
        while self._heap:
            _, _, frame = heapq.heappop(self._heap)
            if self.faults.active("bus_off", 0, self.now()) is not None:
                self.stats["bus_off_lost"] += 1
                continue
            if nowait is not None:
                nowait(frame)
            else:
                await link.send(frame)
            if self.log is not None:
                self.log(frame)
            self._overhear(frame)

    def _kick(self) -> None:
        """A frame was queued: the next pass runs on the next loop turn (as the sender task,
        woken, would), replacing the head's timer, unless one is pending or running."""
        if self._emitting or self._next_soon:
            return
        if self._next is not None:
            self._next.cancel()
        self._next = asyncio.get_running_loop().call_soon(self._emit_due)
        self._next_soon = True

    def _emit_due(self) -> None:
        """One pass of :meth:`_sender` on an immediate link, as a loop callback: every frame
        that is due goes out, then a loop timer waits for the next (the same ``now + (due -
        now)`` instant the task's wait reckons, so frames keep their times to the bit)."""
        self._next, self._next_soon = None, False
        link = self._paced_link
        if link is None:
            return
        self._emitting = True
        faults = self.faults
        try:
            while self._heap:
                due = self._heap[0][0]
                now = self.now()
                if due > now:
                    self._next = asyncio.get_running_loop().call_later(due - now, self._emit_due)
                    return
                _, _, frame = heapq.heappop(self._heap)
                if not faults.empty and faults.active("bus_off", 0, self.now()) is not None:
                    self.stats["bus_off_lost"] += 1
                    continue
                self.advance(self.now())
                link.send_nowait(frame)
                if self.log is not None:
                    self.log(frame)
                self._overhear(frame)
        except LinkError as e:  # the link closed: the sender task would have ended with it
            self._emit_error = e
            self._paced_link = None
        finally:
            self._emitting = False

    def _queue(self, due: float, frame: CanFrame) -> None:
        self._seq += 1
        heapq.heappush(self._heap, (due, self._seq, frame))
        if self._wakeup is not None:
            _wake(self._wakeup)
        elif self._paced_link is not None:
            self._kick()

    # --- frames in ---------------------------------------------------------------------------
    def on_frame(self, frame: CanFrame) -> None:
        """Handle one frame from the wire (public for direct-call tests)."""
        now = self.now()
        faults = self.faults
        if not faults.empty:
            if faults.active("bus_off", 0, now) is not None:
                self.stats["bus_off_lost"] += 1
                self._report_bus_off()
                return
            directed_to = 0 if frame.can_id & (GROUP_FLAG | FROM_MASK) else frame.can_id
            if faults.take("tx_loss", directed_to, frame.data[0] & 0x7F if frame.data else -1, now):
                self.stats["tx_lost"] += 1
                return
        self.advance(now)
        self.wire.observe(frame, now)
        if self.log is not None:
            self.log(frame)
        if frame.can_id & FROM_MASK:
            self._overhear(frame)  # another node's frame (e.g. a puck on a shared bus)
            return
        self.stats["host_frames"] += 1
        try:
            req = parse_host_frame(frame)
        except ProtocolError:
            self.stats["bad_frames"] += 1
            return
        self._dispatch(req, now)

    def _targets(self, dest: int, group: bool) -> tuple[Puck, ...]:
        """The devices that listen to ``dest`` (``Puck.listens``, in device order)."""
        if group:
            return self._in_group(dest)
        d = self.devices.get(dest)
        return (d,) if d is not None and d.node == dest else ()

    def _in_group(self, group: int) -> tuple[Puck, ...]:
        """The devices with ``group`` among their GRPA/B/C, in device order: from a table made
        per group and kept until a property store changes (``PropertyStore.edits``), instead
        of asking every device per frame."""
        if self._groups_at != PropertyStore.edits:
            self._groups = {}
            self._groups_at = PropertyStore.edits
        members = self._groups.get(group)
        if members is None:
            members = self._groups[group] = tuple(d for d in self.devices.values() if group in d.groups)
        return members

    def _dispatch(self, req: GetRequest | SetRequest | TorqueCommand, now: float) -> None:
        if isinstance(req, TorqueCommand):
            for d in self._targets(req.group, True):
                d.on_torques(req)
        elif isinstance(req, SetRequest):
            for d in self._targets(req.dest, req.group):
                if not req.group or d.obeys_groups:
                    d.on_set(req.prop_id, req.value)
        else:
            if req.group and req.dest == _WAM and req.prop_id == _P:
                self.wire.cycle_start(now)
            replies: list[CanFrame] = []
            for d in self._targets(req.dest, req.group):
                if not req.group or d.obeys_groups:
                    replies += d.on_get(req.prop_id)
            self._send_replies(replies, now)
            # a GET changes no puck's mode or command: only torques that follow the plant's
            # state can differ from what the last event applied (most frames of a cycle)
            if not self.arm.torques_vary():
                return
        self._torques_changed()

    def _send_replies(self, replies: list[CanFrame], now: float) -> None:
        if self.faults.empty:  # nothing to drop, delay, corrupt or duplicate: all ready at once
            t = now + self.wire.latency
            ready = [(t, frame) for frame in replies]
        else:
            ready = self._faulted(replies, now)
        for due, frame in self.wire.schedule(ready):
            self.stats["replies"] += 1
            self._queue(due if self.cfg.timing.enabled else now, frame)

    def _faulted(self, replies: list[CanFrame], now: float) -> list[tuple[float, CanFrame]]:
        """The replies that the fault set lets through, each with its ready time, s; delayed
        ones are queued for their own later time here."""
        ready: list[tuple[float, CanFrame]] = []
        for original in replies:
            frame = original
            node = (frame.can_id & FROM_MASK) >> NODE_ID_BITS
            if frame.can_id & DEST_MASK == _POSITIONS:
                prop = _P
            else:
                prop = frame.data[0] & PROP_MASK if frame.data else -1
            if self.faults.take("drop", node, prop, now) is not None:
                self.stats["dropped"] += 1
                continue
            t = now + self.wire.latency
            delay = self.faults.take("delay", node, prop, now)
            bad = self.faults.take("corrupt", node, prop, now)
            if bad is not None and bad.byte < len(frame.data):
                data = bytearray(frame.data)
                data[bad.byte] ^= bad.xor
                frame = CanFrame(frame.can_id, bytes(data))
                self.stats["corrupted"] += 1
            copies = 2 if self.faults.take("duplicate", node, prop, now) is not None else 1
            self.stats["duplicated"] += copies - 1
            for _ in range(copies):
                if delay is not None:
                    # a delayed reply leaves the arbitration of its batch: it is queued for
                    # its own later time and does not hold the modelled wire meanwhile
                    self.stats["delayed"] += 1
                    self._queue(t + delay.value + self.wire.duration(frame), frame)
                else:
                    ready.append((t, frame))
        return ready

    def _overhear(self, frame: CanFrame) -> None:
        """Our own (or another node's) puck→group frame reaches the pucks in that group."""
        if not frame.can_id & GROUP_FLAG:
            return
        group, sender = frame.can_id & 0x1F, (frame.can_id & FROM_MASK) >> 5
        is_set = len(frame.data) in (4, 6) and bool(frame.data[0] & 0x80) and group in (0, 1, 2, 4, 5)
        # the members are taken before the first is told: what a device does with the frame
        # changes its own store at most, and its membership was read already
        for d in self._in_group(group):
            if d.node != sender:
                try:
                    if is_set and d.obeys_groups:
                        d.on_set(frame.data[0] & 0x7F, int.from_bytes(frame.data[2:], "little", signed=True))
                    else:
                        d.overhear(frame)
                except ProtocolError:
                    self.stats["bad_frames"] += 1
        if is_set:
            self._torques_changed()

    # --- safety effects -------------------------------------------------------------------
    def _safety_changed(self, mode: SafetyMode, reason: str) -> None:
        """The safety puck changed MODE: tell the motor pucks (broadcast 0x540, §3.3)."""
        now = self.now()
        if mode == SafetyMode.ESTOP:
            for d in self.devices.values():
                if d is not self.safety:
                    d.reboot_to_monitor()
        value = SafetyMode.ACTIVE if mode == SafetyMode.ACTIVE else SafetyMode.ESTOP
        frame = make_set(Group.WHOLE_BUS, _MODE, value, group=True, dlc=4, sender=Node.SAFETY)
        self.stats["broadcasts"] += 1
        self._overhear(frame)
        for due, f in self.wire.schedule([(now + self.wire.latency, frame)]):
            self._queue(due if self.cfg.timing.enabled else now, f)
        self._torques_changed()

    def _report_bus_off(self) -> None:
        if not self._bus_off_reported and self.on_bus_off is not None:
            self._bus_off_reported = True
            task = asyncio.get_running_loop().create_task(self.on_bus_off())
            self._side_tasks.add(task)
            task.add_done_callback(self._side_tasks.discard)

    # --- run-time control API ---------------------------------------------------------------
    def press(self, button: str) -> bool:
        """Pendant button ``estop`` | ``idle`` | ``activate``; returns whether MODE changed."""
        if button not in ("estop", "idle", "activate"):
            raise ConfigError(f"unknown pendant button {button!r}", value=button,
                              expected="estop, idle, activate")
        self.advance(self.now())
        changed = self.safety.press(button)
        self._torques_changed()
        return changed

    def set_pendant(self, mode: str) -> None:
        if mode not in ("auto", "manual"):
            raise ConfigError(f"unknown pendant mode {mode!r}", value=mode, expected="auto, manual")
        self.safety.pendant_mode = mode  # type: ignore[assignment]

    def inject(self, spec: FaultConfig | Mapping[str, Any], *, t0: float | None = None) -> None:
        """Add a fault now (``start_s`` counts from now, or from ``t0``)."""
        if not isinstance(spec, FaultConfig):
            spec = from_mapping(FaultConfig, spec, "fault")
        start = self.now() if t0 is None else t0
        self.faults.add(spec, start)
        if spec.kind == "reset_to_monitor":
            self.call_later(start + spec.start_s - self.now(), lambda: self._reset(spec))
        if spec.kind == "bus_off":
            self._bus_off_reported = False
            if spec.start_s <= 0:
                self._report_bus_off()

    def _reset(self, spec: FaultConfig) -> None:
        for m in self.motors:
            if spec.puck in (0, m.node):
                m.reboot_to_monitor()
                if spec.value == 1:
                    m.lose_position()

    def task_errors(self) -> list[BaseException]:
        """Exceptions that ended the emulator's tasks (a crash; should always be empty)."""
        errors = [e for t in self._tasks
                  if t.done() and not t.cancelled() and (e := t.exception()) is not None]
        return errors if self._emit_error is None else [*errors, self._emit_error]

    def clear_faults(self, kind: str | None = None) -> int:
        return self.faults.clear(kind)

    def state(self) -> dict[str, object]:
        """A JSON-friendly snapshot: safety, pucks, plant, wire and counters."""
        self.advance(self.now())
        w = self.wire.stats
        return {
            "name": self.cfg.name, "time": self.now() - self._t0,
            "safety": self.safety.state(),
            "pucks": [d.state() for d in self.devices.values() if d is not self.safety],
            "q": [round(float(v), 6) for v in self.plant.joint_positions()],
            "wire": {"cycles": w.cycles, "last_period_s": w.last_period_s, "last_busy_s": w.last_busy_s,
                     "last_utilisation": w.last_utilisation, "max_utilisation": w.max_utilisation,
                     "mean_utilisation": w.mean_utilisation},
            "stats": dict(self.stats),
            "faults": self.faults.describe(),
        }
