"""The per-arm daemon: one control cycle per release point, the A.3 task around it.

:class:`ArmDaemon` composes the ports of ``daemons.arm.ports`` -- pucks, rail, ring, estimator,
control law -- on a :class:`~wamcell.clock.Clock`. One cycle (ARCHITECTURE "One control cycle"):

1. ``GET P`` to group 4; the rail's position is the reply to the ``TPX;PA`` sent at the end of
   the previous cycle (pipelined, see below);
2. the estimator turns positions into q, q̇ (Kalman, B.2);
3. this arm's record goes to the ring, the peer's is read (age = staleness);
4. the task machine (``daemons.arm.task``) moves on; the desired object pose follows from it;
5. the control law gives joint torques and the rail force; (3.5) turns the force into the
   next rail target;
6. packed torques go out; ``TPX;PA`` with the new rail target goes out and its reply is
   awaited in the background; a telemetry record is written; the watchdog is kicked.

**The rail exchange is pipelined** (real time, issue 12): its round trip to a busy controller
(the emulated cell: 1-6 ms) would otherwise sit inside the 2 ms cycle. The thesis's A.1.2 puts
``TPX`` and the previous cycle's ``PA`` in one instance; here ``TPX;PA`` goes out at the end of
cycle k with cycle k's target and its reply is used at cycle k+1. Why it is safe: the rail is a
stiff position servo (the Galil's PT tracking) and the law uses its position only for the base
of the arm's kinematic chain; the reply is less than one period old when used (at the thesis's
rail speeds, < 0.1 m/s, under 0.2 mm), while the target reaches the Galil one cycle *earlier*
than in A.1.2. A reply still on its way at the next cycle is ridden through on the last
position (counted in ``rail_pending``, no second request is queued behind it); the driver's own
timeout bounds the wait (a ``LinkTimeout``: ridden through ``RAIL_TIMEOUTS_ALLOWED`` times in a
row, then a fault, as before).

Each phase of the cycle is timed (``phase_<name>_p50_us`` / ``_p99_us`` / ``_max_us`` in the
result's ``loop``: ``pucks`` the positions exchange, ``law`` estimator + task + control law,
``torques`` the packed torques out, ``rail`` starting the next ``TPX;PA``, ``ring`` the record
published, ``telemetry`` the record handed to the writer thread), on ``time.perf_counter``.

Built for the deadline: once start-up is done the heap is collected and frozen (in the daemon
process, ``freeze_heap``)
-- ``gc.freeze()``: what start-up built is never scanned again, so a collection during the run
only walks what the cycles themselves allocate -- and the collections that still happen while
cycling are counted with their longest pause (:class:`GcWatch`, in the result's ``loop``).

Faults (any ``WamcellError`` from a part, or a non-finite command) take the arm safe: the rail
stops, the arm holds on gravity compensation for ``ramp_s`` if its bus still works, then the
pucks go idle; the reason is logged and returned. SIGTERM asks for the graceful stop (ramp to
a safe hold, then idle); SIGHUP reloads the impedance gains after validating them.
"""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import logging
import math
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np

from controller import fastmath
from controller.object_pose import ObjectTarget
from daemons.arm import task
from daemons.arm.ports import Law, LawInput, LawOutput, PeerRecord, PeerView, Pucks, Rail, Ring, Vector
from daemons.arm.trajectory import DesiredMotion, Schedule
from daemons.loop import PeriodicLoop, Samples, Tick
from daemons.systemd import Notifier
from daemons.telemetry import ARM_CYCLE, TelemetryWriter
from wamcell.clock import Clock
from wamcell.errors import ControlError, LinkTimeout, WamcellError
from wamcell.scenario import ImpedanceGains, Scenario
from wamcell.states import State
from wamcell.telemetry_thread import ThreadedWriter

A = TypeVar("A")
B = TypeVar("B")

#: consecutive late rail replies ridden through before the timeout is a fault
RAIL_TIMEOUTS_ALLOWED = 5
#: the leader raises the trigger this many periods ahead, so the peer sees it in time (A.3)
TRIGGER_LEAD_CYCLES = 10
#: joint damping of the hold before and at activation (gravity compensation plus this), N·m·s/rad,
#: joints 1-7 (our choice: a few N·m at 1 rad/s on the big joints; the thesis gives none)
HOLD_DAMPING_NMS = np.array([4.0, 4.0, 2.0, 2.0, 0.5, 0.5, 0.1])
#: during start-up (homing, puck start-up) a peer seen and then silent this long is lost, s
#: (its dropped liveliness, age = inf, is seen at once)
STARTUP_PEER_STALE_S = 1.0
#: default bound on waiting for the operator's Shift-Activate and for the shared trigger, s
WAIT_BOUND_S = 60.0
#: the timed phases of one cycle (module doc)
PHASES = ("pucks", "law", "torques", "rail", "ring", "telemetry")


class Estimator:
    """Positions → (q, q̇) for the 8 axes by differences (tests); the daemon proper uses the
    Kalman filter of B.2 (``daemons.arm.estimator``)."""

    def __init__(self) -> None:
        self._last: tuple[float, Vector] | None = None

    def update(self, t: float, q: Vector) -> tuple[Vector, Vector]:
        if self._last is None or t <= self._last[0]:
            qd = np.zeros_like(q)
        else:
            qd = (q - self._last[1]) / (t - self._last[0])
        self._last = (t, q.copy())
        return q, qd


def hold_command(law: Law, gains: ImpedanceGains, t: float, q: Vector, qd: Vector) -> LawOutput:
    """The hold before and at activation: the law at scale 0 (gravity compensation, the
    nullspace springs on the posture ``law.hold_posture`` was given) at rest where the arm is,
    minus joint damping ``HOLD_DAMPING_NMS`` · q̇ (N·m; ``q``, ``qd``: (8,), rail first)."""
    target = ObjectTarget.at_rest(law.home_object_pose(q))
    out = law.compute(LawInput(t, q, qd, target, False, 0.0, gains, None))
    tau = np.asarray(out.tau, dtype=np.float64) - HOLD_DAMPING_NMS * qd[1:8]
    return dataclasses.replace(out, tau=tau)


def _ignore(status: task.TaskStatus) -> None:
    """No one listens for state changes."""


async def _together(a: Coroutine[Any, Any, A], b: Coroutine[Any, Any, B]) -> tuple[A, B]:
    """Await two exchanges concurrently; if one fails, the other is cancelled (so no driver is
    left mid-request when the arm goes safe) and the first error propagates."""
    ta, tb = asyncio.ensure_future(a), asyncio.ensure_future(b)
    try:
        return await ta, await tb
    except BaseException:
        for t in (ta, tb):
            t.cancel()
        await asyncio.gather(ta, tb, return_exceptions=True)
        raise


class GcWatch:
    """Counts the garbage collections of each generation and times them (``gc.callbacks``)."""

    def __init__(self) -> None:
        self.collections = [0, 0, 0]
        self.pause_max_s = 0.0
        self.pause_total_s = 0.0
        self._t = 0.0
        self._on = False

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t = time.perf_counter()
            return
        pause = time.perf_counter() - self._t
        self.collections[info.get("generation", 0)] += 1
        self.pause_total_s += pause
        self.pause_max_s = max(self.pause_max_s, pause)

    def start(self, *, freeze: bool = True) -> None:
        """Collect and (``freeze``) freeze what exists now, then count from here."""
        if freeze:
            gc.collect()
            gc.freeze()
        if not self._on:
            gc.callbacks.append(self._callback)
            self._on = True

    def stop(self) -> None:
        if self._on:
            gc.callbacks.remove(self._callback)
            self._on = False

    def as_dict(self) -> dict[str, float | int]:
        return {"gc_gen0": self.collections[0], "gc_gen1": self.collections[1],
                "gc_gen2": self.collections[2], "gc_pause_max_us": self.pause_max_s * 1e6,
                "gc_pause_total_ms": self.pause_total_s * 1e3}


class Estimating(Protocol):
    def update(self, t: float, q: Vector) -> tuple[Vector, Vector]: ...


@dataclass(frozen=True)
class Result:
    side: str
    state: State
    reason: str
    completed: bool     #: the task ran through HOLD to its graceful stop
    cycles: int
    loop: dict[str, float | int]
    ready: bool = True  #: start-up finished (False: it was aborted, e.g. the peer was lost)


class ArmDaemon:
    """One arm's controller; build it with its parts, then ``await run()``."""

    def __init__(self, scenario: Scenario, side: str, *, clock: Clock, pucks: Pucks, rail: Rail,
                 ring: Ring, law: Law, leader: bool, estimator: Estimating | None = None,
                 telemetry: TelemetryWriter | ThreadedWriter | None = None, notifier: Notifier | None = None,
                 log: logging.Logger | None = None, wait_bound_s: float = WAIT_BOUND_S,
                 hold_until_active: bool = True,
                 on_state: Callable[[task.TaskStatus], None] | None = None) -> None:
        self.scenario, self.side, self.clock = scenario, side, clock
        self.pucks, self.rail, self.ring, self.law = pucks, rail, ring, law
        self.leader = leader
        self.estimator = estimator or Estimator()
        self.telemetry = telemetry
        self.notifier = notifier or Notifier({})
        self.log = log or logging.getLogger(f"wamcell.arm.{side}")
        #: called with the new status on every change of state (the process's status line)
        self.on_state = on_state or _ignore
        self.gains: ImpedanceGains = scenario.gains
        self.loop = PeriodicLoop(clock, scenario.period_s)
        self.status = task.TaskStatus(State.STARTUP, 0.0, "start-up")
        self._stop = False
        self._reload: Callable[[], ImpedanceGains] | None = None
        self._trigger_at: float | None = None
        self._rail_target = scenario.rail.initial_m
        self._last_desired: DesiredMotion | None = None
        self._schedule: Schedule | None = None
        self._rail_last: float | None = None
        self._rail_late = 0
        self.rail_timeouts = 0  #: TPX;PA replies that came too late (ridden through)
        self.gc = GcWatch()
        self.rail_rtt = Samples()   #: TPX;PA request to reply, s
        #: cycles that used the last rail position because the pipelined reply was still on its way
        self.rail_pending = 0
        #: cycles whose puck replies were not all in time (the estimate was not updated)
        self.stale_positions = 0
        self._estimate: tuple[Vector, Vector] | None = None
        self._rail_task: asyncio.Task[float] | None = None
        #: time per phase of the cycle (module doc), s
        self.phases = {name: Samples() for name in PHASES}
        #: cooperative cycles: the peer record's age when the law used it (now - its release time), s
        self.peer_age = Samples()
        #: gc.freeze() after start-up: the daemon process (app) turns it on; off by default for
        #: the simulated runner and tests, where one process builds many daemons
        self.freeze_heap = False
        #: bound on each operator / peer wait: Shift-Activate, the shared trigger, s
        self.wait_bound_s = wait_bound_s
        #: hold the arm (gravity compensation + joint damping) until the safety puck is ACTIVE and
        #: start the task from there (issue 17: never released unheld at activation)
        self.hold_until_active = hold_until_active
        self._peer_seen = False
        self._hold_since: float | None = None
        self.topic = f"/{side}/cycle"
        if telemetry is not None:
            telemetry.channel(self.topic, ARM_CYCLE)

    # -- signals (wired by __main__ with loop.add_signal_handler)
    def request_stop(self) -> None:
        """SIGTERM: ramp to a safe hold, then idle."""
        self._stop = True

    def request_reload(self, load_gains: Callable[[], ImpedanceGains]) -> None:
        """SIGHUP: ``load_gains`` is called at the next cycle; invalid gains are refused."""
        self._reload = load_gains

    def _apply_reload(self) -> None:
        load, self._reload = self._reload, None
        if load is None:
            return
        try:
            gains = load()
        except WamcellError as e:
            self.log.warning("gains not reloaded, keeping the old ones: %s", e)
            return
        if len(gains.kv) != len(self.gains.kv):
            self.log.warning("gains not reloaded: %d axes, expected %d", len(gains.kv), len(self.gains.kv))
            return
        self.gains = gains
        self.log.info("gains reloaded: law=%s K0=%s", gains.law, [round(k, 3) for k in gains.k0])

    # -- the run
    async def run(self) -> Result:
        try:
            # The rail first (A.3: "the RTU must be homed and moved into its initial position"
            # before the controller begins): once the pucks are ACTIVE the safety puck wants
            # position traffic every cycle, which a homing wait would starve.
            lost = await self._start_parts()
        except WamcellError as e:
            return await self._fault(f"start-up failed: {e}")
        if lost is not None:
            return await self._abort_start(lost)
        self.notifier.ready(f"{self.side}: running")
        self.log.info("%s: start-up done, %s Hz control", self.side, round(self.scenario.rate_hz))
        self.gc.start(freeze=self.freeze_heap)
        # Release points on multiples of the period of the shared clock: both arms' cycles line
        # up, so a trigger time is reached by both in the same cycle (A.3).
        period = self.scenario.period_s
        async for tick in self.loop.ticks(start=math.ceil(self.clock.now() / period) * period):
            if self.status.state in task.FINAL:
                break
            try:
                await self._cycle(tick)
            except WamcellError as e:
                return await self._fault(str(e))
            except Exception as e:  # a bug must still take the arm safe, and say why
                self.log.exception("%s: unexpected error in the control cycle", self.side)
                return await self._fault(f"internal error: {type(e).__name__}: {e}")
            if self._healthy():  # a loop that cycles on a broken arm must let systemd see it
                self.notifier.watchdog(tick.wake)
        return await self._finish()

    async def _start_parts(self) -> str | None:
        """Rail homing, then the pucks' start-up, while watching the peer: the reason if the
        peer was lost meanwhile (the start-up is then cancelled), else ``None``."""
        async def parts() -> None:
            self._set_state(State.RAIL_HOMING, "rail homing and move to start")
            self.notifier.status("start-up: rail homing")
            await self.rail.start()
            self.notifier.status("start-up: pucks")
            self._set_state(State.STARTUP, "start-up")
            await self.pucks.start()

        work = asyncio.ensure_future(parts())
        watch = asyncio.ensure_future(self._watch_peer_at_start())
        try:
            await asyncio.wait({work, watch}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in (work, watch):
                if not t.done():
                    t.cancel()
            await asyncio.gather(work, watch, return_exceptions=True)
        if not work.cancelled() and work.exception() is None:
            return None
        if watch.done() and not watch.cancelled() and watch.exception() is None:
            return watch.result()
        work.result()  # raises the start-up's error
        return None  # pragma: no cover

    async def _watch_peer_at_start(self) -> str:
        """Returns once a peer that was seen is lost (liveliness dropped, silent for
        ``STARTUP_PEER_STALE_S`` or unhealthy); runs until cancelled otherwise."""
        while True:
            await asyncio.sleep(0.01)
            peer = self.ring.peer()
            if peer is None:
                continue
            if not peer.record.healthy:
                return f"peer {peer.record.side} reports a fault during start-up"
            if peer.age_s > STARTUP_PEER_STALE_S:
                return f"peer lost during start-up (last seen {peer.age_s:.3g} s ago)"

    async def _abort_start(self, reason: str) -> Result:
        self.log.error("%s: start-up aborted: %s", self.side, reason)
        await self._rail_quiet()
        for action in (self.rail.stop, self.pucks.idle):
            try:
                await action()
            except WamcellError as e:
                self.log.error("%s: while aborting the start-up: %s", self.side, e)
        return Result(self.side, self.status.state, f"start-up aborted: {reason}", False,
                      self.loop.cycles, self.loop.stats().as_dict(), ready=False)

    def _pucks_active(self) -> bool:
        """Whether the arm obeys torques (the safety puck ACTIVE); fakes without the
        attribute count as active."""
        return not self.hold_until_active or bool(getattr(self.pucks, "active", True))

    def _healthy(self) -> bool:
        """What the watchdog kick vouches for: the pucks' own health (driver ready, the safety
        puck not dropped out of ACTIVE) -- fakes without the attribute count as healthy."""
        return bool(getattr(self.pucks, "healthy", True)) and self.status.state != State.FAULT

    def _set_state(self, state: State, reason: str, t: float = 0.0) -> None:
        self.status = task.TaskStatus(state, t, reason)
        self.on_state(self.status)

    async def _cycle(self, tick: Tick) -> None:
        k, t = tick.k, tick.release
        self._apply_reload()
        ph, clock = self.phases, time.perf_counter
        t_a = clock()
        if self._rail_task is None:  # the first cycle: nothing in flight yet
            joints, rail_m = await _together(self.pucks.read_positions(), self._rail_exchange())
        else:
            joints = await self.pucks.read_positions()
            rail_m = self._rail_take()
        t_b = clock()
        ph["pucks"].add(t_b - t_a)
        if self._estimate is None or getattr(self.pucks, "fresh", True):
            self._estimate = self.estimator.update(t, np.concatenate(([rail_m], joints)))
        else:
            # some replies missed the cycle: those counts are an earlier cycle's. Fed to the
            # filter as if sampled now, the next fresh sample reads as a jump -- a velocity
            # spike, and a damping-torque kick (the VL2 trips after irregular cycles). The
            # filter waits for fresh counts instead (it takes the real interval, rtestimator).
            self.stale_positions += 1
        q, qd = self._estimate
        peer = self.ring.peer()
        peer_ok = (peer is not None and peer.age_s <= self.scenario.timeline.peer_timeout_s
                   and peer.record.healthy)
        self._peer_seen = self._peer_seen or peer_ok
        peer_lost = self._peer_seen and not peer_ok
        if self.status.state in (State.STARTUP, State.RAIL_HOMING):
            if not self._pucks_active() or self._stop:
                await self._hold_for_activation(tick, q, qd, rail_m=rail_m, peer=peer, peer_lost=peer_lost)
                return
            # the first cycle the safety puck is ACTIVE: the task starts from where the arm is
            # (it was held there), never from a trajectory that ran on while the arm was off
            self.status = task.start(t)
            self._schedule = Schedule(self.scenario, self.law.home_object_pose(q))
            self.law.hold_posture(q)
        self._maybe_trigger(t, peer)
        trigger = self._trigger_at if self.leader else (peer.record.trigger_at if peer else None)
        prev = self.status
        end = None
        if prev.state in (State.APPROACH, State.WAIT_TRIGGER):
            if peer_lost:
                end = "peer lost before the trigger: stopping"
            elif prev.state == State.WAIT_TRIGGER and prev.elapsed(t) > self.wait_bound_s:
                end = f"no trigger within {self.wait_bound_s:g} s: stopping"
        self.status = task.step(prev, task.Observation(t, peer_ok, trigger, self._stop or end is not None),
                                self.scenario.timeline, self.scenario.path.duration_s)
        if end is not None and self.status.state == State.STOPPING:
            self.status = dataclasses.replace(self.status, reason=end)
        if self.status.state != prev.state:
            self._on_transition(prev)
            if self.status.state == State.WAIT_TRIGGER:
                self.law.hold_posture(q)  # the grasp posture is the one to keep (2.45)/(2.46)
        if peer is not None and self.status.state in (State.COOPERATIVE, State.HOLD):
            self.peer_age.add(self.clock.now() - peer.record.t)  # what the law sees: sample to use
        out = self._control(t, q, qd, peer)
        t_c = clock()
        ph["law"].add(t_c - t_b)
        await self.pucks.send_torques(out.tau)
        t_d = clock()
        ph["torques"].add(t_d - t_c)
        # np.clip's ufunc without its wrappers (a float went through asarray and _wrapit): the same value
        self._rail_target = float(fastmath.clip(out.rail_target, 0.0, self.scenario.rail.track_m))
        self._rail_send()
        t_e = clock()
        ph["rail"].add(t_e - t_d)
        own_pose, own_twist = out.own if out.own is not None else (out.x, np.zeros(6))
        await self.ring.publish(PeerRecord(  # plain floats (tolist): no numpy scalar per value
            self.side, k, t, self.status.state, tuple(out.tool.ravel().tolist()),
            tuple(own_pose.ravel().tolist()), self._trigger_at if self.leader else None,
            twist=tuple(np.asarray(own_twist, dtype=np.float64).tolist())))
        t_f = clock()
        ph["ring"].add(t_f - t_e)
        self._record(tick, q, qd, out, rail_m=rail_m, peer_age=peer.age_s if peer else float("inf"))
        ph["telemetry"].add(clock() - t_f)

    async def _hold_for_activation(self, tick: Tick, q: Vector, qd: Vector, *, rail_m: float,
                                   peer: PeerView | None, peer_lost: bool) -> None:
        """Before the safety puck is ACTIVE: gravity compensation and joint damping (ignored by
        IDLE pucks, in force from the very cycle they go ACTIVE, so the arm is held, never
        dropped), the rail kept at its start. Bounded: no Shift-Activate within
        ``wait_bound_s``, a lost peer or a stop request end the run (IDLE, not completed)."""
        t = tick.release
        ph, clock = self.phases, time.perf_counter
        t_b = clock()
        if self._hold_since is None:
            self._hold_since = t
            # the nullspace springs (2.45)/(2.46) hold *this* posture: without it they pull toward
            # the law's default set points -- 30-40 N·m on joints 2 and 4, in force the cycle the
            # pucks go ACTIVE: the arm was kicked, not held (the VL2 trips after Shift-Activate)
            self.law.hold_posture(q)
            self.status = task.TaskStatus(State.STARTUP, t, "held, waiting for Shift-Activate")
            self.notifier.status(f"{self.side}: held, waiting for Shift-Activate")
        why = None
        if self._stop:
            why = "stopped before activation"
        elif peer_lost:
            why = "peer lost before activation"
        elif t - self._hold_since > self.wait_bound_s:
            why = f"not activated within {self.wait_bound_s:g} s"
        out = hold_command(self.law, self.gains, t, q, qd)
        tau = np.asarray(out.tau, dtype=np.float64)
        if why is not None:
            tau = np.zeros(7)
            self.log.warning("%s: %s", self.side, why)
            self.status = task.TaskStatus(State.IDLE, t, why)
        if not np.isfinite(tau).all():
            raise ControlError(f"{self.side}: non-finite hold torque {tau}")
        out = LawOutput(tau, 0.0, self._rail_target, out.tool, out.x, out.telemetry)
        t_c = clock()
        ph["law"].add(t_c - t_b)
        # the hold goes out even before the pucks are seen ACTIVE (adapters.DriverPucks.send_hold)
        send = self.pucks.send_torques if why is not None else getattr(self.pucks, "send_hold",
                                                                        self.pucks.send_torques)
        await send(tau)
        t_d = clock()
        ph["torques"].add(t_d - t_c)
        self._rail_send()
        t_e = clock()
        ph["rail"].add(t_e - t_d)
        eye = tuple(np.eye(4).ravel().tolist())
        await self.ring.publish(PeerRecord(self.side, tick.k, t, self.status.state,
                                           tuple(out.tool.ravel().tolist()), eye, None))
        t_f = clock()
        ph["ring"].add(t_f - t_e)
        self._record(tick, q, qd, out, rail_m=rail_m, peer_age=peer.age_s if peer else float("inf"))
        ph["telemetry"].add(clock() - t_f)

    def _rail_send(self) -> None:
        """``TPX;PA`` with the current target, its reply awaited in the background (module doc);
        nothing if the last one is still on its way."""
        if self._rail_task is None:  # taken by this cycle (a reply still on its way is not)
            self._rail_task = asyncio.ensure_future(self._rail_call(self._rail_target))

    async def _rail_call(self, target_m: float) -> float:
        t0 = self.clock.now()
        rail_m = await self.rail.exchange(target_m)
        self.rail_rtt.add(self.clock.now() - t0)
        return rail_m

    def _rail_take(self) -> float:
        """The rail position from the exchange started last cycle: its reply, the last position
        if it is still on its way, or (a ``LinkTimeout``) ridden through as in
        :meth:`_rail_exchange`; any other error propagates."""
        task = self._rail_task
        assert task is not None
        if not task.done():
            self.rail_pending += 1
            assert self._rail_last is not None
            return self._rail_last
        self._rail_task = None
        try:
            rail_m = task.result()
        except LinkTimeout as e:
            return self._rail_timed_out(e)
        self._rail_late = 0
        self._rail_last = rail_m
        return rail_m

    def _rail_timed_out(self, exc: LinkTimeout) -> float:
        self.rail_timeouts += 1
        self._rail_late += 1
        if self._rail_late > RAIL_TIMEOUTS_ALLOWED or self._rail_last is None:
            raise exc
        return self._rail_last

    async def _rail_quiet(self) -> None:
        """No exchange in flight (before the rail is stopped: one request at a time)."""
        task, self._rail_task = self._rail_task, None
        if task is not None and not task.done():
            task.cancel()
        if task is not None:
            await asyncio.gather(task, return_exceptions=True)

    async def _rail_exchange(self) -> float:
        """TPX;PA; a late reply is ridden through on the last position (the rail is a stiff
        position servo: one stale sample is harmless), up to ``RAIL_TIMEOUTS_ALLOWED`` in a
        row -- the driver reconnects meanwhile -- then the timeout is a fault."""
        try:
            rail_m = await self._rail_call(self._rail_target)
        except LinkTimeout as e:
            return self._rail_timed_out(e)
        self._rail_late = 0
        self._rail_last = rail_m
        return rail_m

    def _maybe_trigger(self, t: float, peer: PeerView | None) -> None:
        """The leader raises the shared trigger once both arms have waited ``settle_s``."""
        if not self.leader or self._trigger_at is not None or self.status.state != State.WAIT_TRIGGER:
            return
        fresh = peer is not None and peer.age_s <= self.scenario.timeline.peer_timeout_s
        if peer is None or not fresh or peer.record.state != State.WAIT_TRIGGER:
            return
        if self.status.elapsed(t) >= self.scenario.timeline.settle_s:
            self._trigger_at = t + TRIGGER_LEAD_CYCLES * self.scenario.period_s
            self.log.info("%s: trigger raised for t=%.3f s", self.side, self._trigger_at)

    def _on_transition(self, prev: task.TaskStatus) -> None:
        st = self.status
        level = logging.WARNING if st.state in (State.SAFE_HOLD, State.FAULT) else logging.INFO
        self.log.log(level, "%s: %s -> %s (%s)", self.side, prev.state.name, st.state.name, st.reason)
        self.notifier.status(f"{self.side}: {st.state.name.lower()} ({st.reason})")
        self.on_state(st)

    def _desired(self, t: float) -> DesiredMotion:
        st = self.status
        assert self._schedule is not None
        if st.state in (State.SAFE_HOLD, State.STOPPING, *task.FINAL) and self._last_desired is not None:
            return self._last_desired.frozen()
        d = self._schedule.at(st, t)
        self._last_desired = d
        return d

    def _control(self, t: float, q: Vector, qd: Vector, peer: PeerView | None) -> LawOutput:
        st = self.status
        d = self._desired(t)
        scale = 1.0
        if st.state == State.STOPPING:
            scale = max(0.0, 1.0 - st.elapsed(t) / self.scenario.timeline.ramp_s)
        if st.state in task.FINAL:
            scale = 0.0
        coop = st.state in (State.COOPERATIVE, State.HOLD) or (
            st.state in (State.SAFE_HOLD, State.STOPPING) and st.hold_from in (State.COOPERATIVE, State.HOLD))
        fresh = peer is not None and peer.age_s <= self.scenario.timeline.peer_timeout_s
        peer_est = None
        if fresh and peer is not None:
            peer_est = (np.array(peer.record.object).reshape(4, 4), np.array(peer.record.twist))
        out = self.law.compute(LawInput(t, q, qd, d.target, coop, scale, self.gains, peer_est))
        if st.state in task.FINAL:
            out = LawOutput(np.zeros(7), 0.0, float(q[0]), out.tool, out.x, out.telemetry)
        if not (np.isfinite(out.tau).all() and np.isfinite(out.rail_force)):
            raise ControlError(f"{self.side}: non-finite command (tau={out.tau}, rail={out.rail_force})")
        return out

    def _record(self, tick: Tick, q: Vector, qd: Vector, out: LawOutput, *, rail_m: float,
                peer_age: float) -> None:
        if self.telemetry is None:
            return
        zeros = np.zeros(6)
        tel = out.telemetry
        d = self._last_desired
        self.telemetry.write(self.topic, tick.release, {
            "t": tick.release, "k": tick.k, "state": int(self.status.state), "q": q, "qd": qd, "tau": out.tau,
            "rail_force": out.rail_force, "rail_position": rail_m, "rail_target": self._rail_target,
            "x": tel.get("x6", zeros), "x_des": d.vector if d is not None else zeros,
            "e": tel.get("e", zeros), "ed": tel.get("ed", zeros),
            "stiffness": tel.get("stiffness", zeros), "f_stiff": tel.get("f_stiff", zeros),
            "f_obj": tel.get("f_obj", zeros), "manip": tel.get("manip", zeros),
            "peer_age": min(peer_age, 1e9), "lateness": tick.lateness,
            "compute": self.loop.last_compute, "missed": self.loop.missed, "overruns": self.loop.overruns,
        })

    async def _fault(self, reason: str) -> Result:
        self.log.error("%s: FAULT: %s -- going safe", self.side, reason)
        self.notifier.status(f"{self.side}: fault: {reason}")
        self.status = task.TaskStatus(State.FAULT, self.clock.now(), reason)
        self.on_state(self.status)
        try:  # tell the peer at once, so it holds without waiting for staleness
            eye = tuple(np.eye(4).ravel())
            await self.ring.publish(PeerRecord(self.side, -1, self.clock.now(), State.FAULT, eye, eye,
                                               None, healthy=False, reason=reason))
        except WamcellError as e:
            self.log.error("%s: could not tell the peer: %s", self.side, e)
        await self._rail_quiet()
        for action in (self.rail.stop, self.pucks.idle):
            try:
                await action()
            except WamcellError as e:
                self.log.error("%s: while going safe: %s", self.side, e)
        return self._result(completed=False)

    async def _finish(self) -> Result:
        self.notifier.stopping(f"{self.side}: {self.status.reason}")
        await self._rail_quiet()
        for action in (self.rail.stop, self.pucks.idle):
            try:
                await action()
            except WamcellError as e:
                self.log.error("%s: while stopping: %s", self.side, e)
        self.log.info("%s", self.loop.stats().line())
        return self._result(completed=self.status.hold_from == State.HOLD and self.status.state == State.IDLE)

    def _result(self, *, completed: bool) -> Result:
        self.gc.stop()
        return Result(self.side, self.status.state, self.status.reason, completed,
                      self.loop.cycles, {**self.loop.stats().as_dict(), **self.loop.percentiles(),
                                         **self.rail_rtt.percentiles_us("rail_rtt"),
                                         **self.peer_age.percentiles_us("peer_age"), **self.gc.as_dict(),
                                         **{k: v for name, ph in self.phases.items()
                                            for k, v in ph.percentiles_us(f"phase_{name}").items()},
                                         "rail_pending": self.rail_pending,
                                         "stale_positions": self.stale_positions})
