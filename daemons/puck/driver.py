"""The host-side WAM puck driver: libbarrett's start-up and control cycle over any CanLink.

Start-up (:meth:`PuckDriver.start`, reference §4.2-§4.4):

1. enumerate ids 1..31 (GET STAT, ``probe_window_s`` each); GET ROLE, VERS, STAT of each;
   arm pucks the pass missed are asked again with the blocking timeout;
2. safety defaults: SET DEF = id, SET LOAD = id, GET STAT for VL1, VL2, TL1, TL2;
3. wait for the safety puck's IDLE (GET MODE every ``idle_poll_s``; an ACTIVE safety puck
   is asked to go IDLE); GET ZERO;
4. wake the pucks in monitor (SET STAT = 2, 10 ms apart, 1 s settle, verify STAT = 2 --
   a silent puck is asked again for up to ``wake_timeout_s``; a puck still in monitor is
   woken again), then GET VERS/STAT again to pick each puck's property table;
5. GET POLES of puck 7 (wam7w = 6, wam7g = 8); GET CTS and IPNM per puck → units;
6. SET MODE = 0 to group 4 (verified per puck);
7. if ZERO != 1: definePosition(home) = SET IFAULT, SET P = floor(j2pp·home) per puck
   (verified by a directed GET P), SET ZERO = 1;
8. like owd, SET IFAULT and SET ZERO = 1 again to (re-)arm the velocity monitor -- an auto
   pendant takes that as the operator's cue to Shift-Activate; one position exchange.

Per cycle (:meth:`cycle`, §5.6): GET P to group 4, seven packed replies (any order) within
``cycle_timeout_s``, then packed torques to groups 1 and 2 -- zero unless the safety puck is
ACTIVE (thesis A.1.1) -- and every ``safety_poll_cycles`` a GET MODE to the safety puck.

Defined reactions (asserted by the component tests):

* a missing, late, duplicated or corrupted reply: that puck keeps its last good counts for
  the cycle, the event is counted in :attr:`stats`; a jump over ``max_jump_counts`` is
  rejected as corruption;
* a puck silent (or rejected) for ``max_missed_cycles`` cycles in a row: zero torques,
  then diagnose (``diagnose_timeout_s`` per GET) --
  safety MODE = ESTOP → :class:`SafetyFault` (state ESTOP); that puck in monitor →
  :class:`DeviceError` (reset); nothing answers → :class:`LinkTimeout` (bus silent);
* a MODE poll reading ESTOP: :class:`SafetyFault` at once (state ESTOP);
* the safety puck leaving ACTIVE (heartbeat, TL2, VL2, Shift-Idle): torques go to zero,
  ``stats.safety_faults`` counts it; :meth:`recover` re-arms;
* unsupported firmware (VERS without a property table) or missing arm pucks at start-up:
  :class:`DeviceError`, nothing is moved;
* a positions counter lost in a reset (P jumped): :meth:`recover` raises
  :class:`DeviceError` ("re-home"), because joint angles would be wrong;
* after any of these, :meth:`recover` re-enumerates, re-wakes, re-reads units, re-arms.
"""

from __future__ import annotations

import asyncio

import numpy as np
import numpy.typing as npt

from daemons.puck.config import DriverConfig
from daemons.puck.startup import ARM, SAFETY_ID, DriverState, StartupSteps
from wamcell.clock import Clock, SimClock, SimEventLoop
from wamcell.errors import ControlError, DeviceError, LinkTimeout, SafetyFault, WamcellError
from wamcell.links.base import CanLink
from wamcell.protocols.puck import make_get, make_wam_torques, wrap22
from wamcell.protocols.puck.states import SafetyMode, Stat


class PuckDriver(StartupSteps):
    """One WAM's pucks over ``link`` on ``clock``. Not thread-safe; one task drives it."""

    def __init__(self, link: CanLink, clock: Clock, config: DriverConfig | None = None) -> None:
        super().__init__(link, clock, config)
        self.client.on_position = self._collect
        self._pt = np.zeros(7)
        self._get_p = make_get(4, 48, group=True)
        self._got: dict[int, int] = {}
        self._t_last = 0.0
        self._collecting = False
        #: every arm puck's reply of this exchange is in; ``_waiter`` is the exchange's wait
        self._complete = False
        self._waiter: asyncio.Future[None] | None = None
        self._poll: asyncio.Future[int] | None = None
        #: whether the last :meth:`positions` got every puck's reply in time (else some counts
        #: are the last good ones, of an earlier cycle)
        self.fresh = False

    @property
    def active(self) -> bool:
        """Whether the safety puck was ACTIVE at the last look (torques are applied)."""
        return self.safety_mode == SafetyMode.ACTIVE

    @property
    def q(self) -> npt.NDArray[np.float64]:
        """Joint angles from the last good counts, rad."""
        return self.transmission.counts_to_joints(self.book.counts)

    # --- start-up --------------------------------------------------------------------------
    async def start(self) -> None:
        """The whole start-up sequence (module docstring); raises on anything unrecoverable."""
        self.client.start()
        self.state = DriverState.STARTING
        await self._enumerate_arm()
        await self._safety_defaults()
        await self._wait_idle()
        zero = await self.client.get(SAFETY_ID, "ZERO")
        await self._wake_monitor_pucks()
        await self._identify_arm()
        await self._read_units()
        await self._mode_zero()
        if zero != 1:
            await self.define_position(self.cfg.home)
        await self._finish_start()

    async def _finish_start(self) -> None:
        await self._arm_safety()
        got, _ = await self._exchange()
        self.book.update(got, None, self._pt.tolist())
        self.state = DriverState.READY
        self._event("ready")

    # --- the control cycle -----------------------------------------------------------------
    def _collect(self, sender: int, position: int, t: float) -> bool:
        if not self._collecting or sender not in ARM:
            return False
        if sender in self._got:
            self.stats.duplicates += 1
        self._got[sender] = position
        if len(self._got) == len(ARM):
            self._t_last = t
            self._complete = True
            if self._waiter is not None:
                _wake(self._waiter)
        return True

    async def _exchange(self) -> tuple[dict[int, int], float | None]:
        """GET P to group 4 and collect the replies: (puck → counts, latency if complete)."""
        self._got = {}
        self._complete = False
        self._collecting = True
        t0 = self.clock.now()
        try:
            await self.client.send(self._get_p)
            await self._wait_replies(t0 + self.cfg.cycle_timeout_s)
        finally:
            self._collecting = False
        return self._got, (self._t_last - t0 if self._complete else None)

    async def positions(self) -> npt.NDArray[np.float64]:
        """The first half of a cycle split in two (the arm daemon computes its torques from
        these positions): GET P, the replies, the bookkeeping; no torques go out. Returns joint
        angles, rad; raises as :meth:`cycle` after ``max_missed_cycles`` silent cycles."""
        if self.state != DriverState.READY:
            raise WamcellError(f"puck driver is {self.state.value}, not ready (start() or recover())")
        got, latency = await self._exchange()
        self.fresh = self.book.update(got, latency, self._pt.tolist())
        st, cl = self.stats, self.client
        st.stale, st.bad_frames, st.broadcasts = cl.stale, cl.bad_frames, cl.broadcasts
        if self.safety_mode == SafetyMode.ESTOP:
            self.state = DriverState.ESTOP
            raise SafetyFault(0, "E-stop: the safety puck reports ESTOP", device="safety")
        if self.book.silent():
            await self._diagnose()
        return self.q

    async def torques(self, torques_nm: npt.ArrayLike, *, gated: bool = True) -> None:
        """The second half: packed torques (zero unless the safety puck is ACTIVE) and, every
        ``safety_poll_cycles``, the GET MODE -- after the position replies, so its reply lands
        while the loop sleeps. Raises :class:`ControlError` for non-finite torques.

        ``gated=False`` (the daemon's hold before activation only): sent whatever the last MODE
        read said. Motor pucks ignore torques until the safety puck's Shift-Activate puts them
        in TORQUE mode (and drop what they held then), so the hold is in force from the first
        frame after activation, not from the first MODE poll that sees it -- as libbarrett
        programs have gravity compensation on before "Shift-Activate"."""
        tau = np.asarray(torques_nm, dtype=np.float64)
        if tau.shape != (7,) or not np.isfinite(tau).all():  # np.all's reduction, without its wrapper
            raise ControlError(f"joint torques must be 7 finite values, got {tau!r}")
        self._pt = self.transmission.puck_torques(tau) if self.active or not gated else np.zeros(7)
        for frame in make_wam_torques(self._pt.tolist()):  # the same values as Python floats
            await self.client.send(frame)
        polls = self.cfg.safety_poll_cycles
        if polls and self.stats.cycles % polls == 0:
            await self._poll_safety()

    async def _wait_replies(self, deadline: float) -> None:
        """Until every reply is in or ``deadline`` (s, on the clock), on one future that the
        last reply (:meth:`_collect`) or the timeout resolves. On simulated time the timeout is
        a loop timer at the instant ``SimClock.sleep_until`` would wake (no task per cycle);
        otherwise it is the clock's own wait in one task, a timerfd on real time (an asyncio
        timer waits whole milliseconds: 1.5 ms became 2-3)."""
        if self._complete:
            return
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        self._waiter = fut
        if isinstance(self.clock, SimClock) and isinstance(loop, SimEventLoop):
            delay = deadline - loop.time()
            timer = loop.call_later(delay if delay > 0 else 0, _wake, fut)
            try:
                await fut
            finally:
                self._waiter = None
                timer.cancel()
            return
        task = asyncio.ensure_future(self._time_out(deadline, fut))
        try:
            await fut
        finally:
            self._waiter = None
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)

    async def _time_out(self, deadline: float, fut: asyncio.Future[None]) -> None:
        await self.clock.sleep_until(deadline)
        _wake(fut)

    async def cycle(self, torques_nm: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """One control cycle: positions in, torques out. Returns joint angles, rad.

        ``torques_nm``: 7 joint torques, N·m (applied only while the safety puck is ACTIVE).
        Raises :class:`ControlError` for non-finite torques (nothing is sent), and
        :class:`SafetyFault` / :class:`DeviceError` / :class:`LinkTimeout` after
        ``max_missed_cycles`` silent cycles (see the module docstring).
        """
        if self.state != DriverState.READY:
            raise WamcellError(f"puck driver is {self.state.value}, not ready (start() or recover())")
        tau = np.asarray(torques_nm, dtype=np.float64)
        if tau.shape != (7,) or not np.isfinite(tau).all():
            raise ControlError(f"joint torques must be 7 finite values, got {tau!r}")
        got, latency = await self._exchange()
        active = self.safety_mode == SafetyMode.ACTIVE
        self._pt = self.transmission.puck_torques(tau) if active else np.zeros(7)
        self.book.update(got, latency, self._pt.tolist())
        st, cl = self.stats, self.client
        st.stale, st.bad_frames, st.broadcasts = cl.stale, cl.bad_frames, cl.broadcasts
        for frame in make_wam_torques(self._pt.tolist()):
            await self.client.send(frame)
        polls = self.cfg.safety_poll_cycles
        if polls and self.stats.cycles % polls == 0:
            await self._poll_safety()
        if self.safety_mode == SafetyMode.ESTOP:  # a MODE poll saw it: no need to wait for silence
            self.state = DriverState.ESTOP
            raise SafetyFault(0, "E-stop: the safety puck reports ESTOP", device="safety")
        if self.book.silent():
            await self._diagnose()
        return self.q

    async def _poll_safety(self) -> None:
        self._cancel_poll()
        fut = await self.client.request(SAFETY_ID, "MODE")
        self._poll = fut
        fut.add_done_callback(self._polled)

    def _polled(self, f: asyncio.Future[int]) -> None:
        """The MODE poll's answer (or its cancellation)."""
        if not f.cancelled() and f.exception() is None:
            try:
                self._mode(f.result())
            except DeviceError:
                self.client.bad_frames += 1

    def _cancel_poll(self) -> None:
        if self._poll is not None and not self._poll.done():
            self._poll.cancel()
        self._poll = None

    async def _diagnose(self) -> None:
        silent = self.book.silent()
        self._cancel_poll()
        # safe stop first: the diagnosis takes up to a few diagnose_timeout_s, and a puck
        # keeps applying its last torque until told otherwise (or the heartbeat idles it)
        self._pt = np.zeros(7)
        for frame in make_wam_torques(list(self._pt)):
            await self.client.send(frame)
        wait = self.cfg.diagnose_timeout_s
        mode = await self.client.try_get(SAFETY_ID, "MODE", wait)
        if mode is not None:
            self._mode(mode)
        if mode == SafetyMode.ESTOP:
            self.state = DriverState.ESTOP
            raise SafetyFault(0, "E-stop: the pucks stopped answering and the safety puck is in ESTOP",
                              device="safety")
        self.state = DriverState.FAULT
        if mode is None and len(silent) == len(ARM):
            raise LinkTimeout(f"bus silent: no position replies for {self.cfg.max_missed_cycles} cycles "
                              "and no safety reply")
        for n in silent:
            stat = await self.client.try_get(n, "STAT", wait)
            if stat == Stat.RESET:
                raise DeviceError(0, f"puck {n} reset to monitor firmware", device=f"puck{n}")
        raise LinkTimeout(f"pucks {silent} gave no usable position for {self.cfg.max_missed_cycles} cycles")

    # --- after a fault -----------------------------------------------------------------------
    async def recover(self, *, define_home: bool = False) -> None:
        """Bring the arm back after an E-stop, a reset, a silent bus or a safety fault.

        Waits for the safety puck's IDLE (the operator's Shift-Idle after an E-stop),
        re-enumerates, wakes what is in monitor, re-reads units, MODE 0, checks the pucks
        still hold their position definition, re-arms (IFAULT, ZERO = 1). If ZERO is 0,
        ``define_home`` redefines P at ``home`` (the arm must be there), else DeviceError.
        """
        self.state = DriverState.STARTING
        self._cancel_poll()
        await self._wait_idle()
        await self._enumerate_arm()
        await self._wake_monitor_pucks()
        await self._read_units()
        await self._mode_zero()
        if await self.client.get(SAFETY_ID, "ZERO") != 1:
            if not define_home:
                self.state = DriverState.FAULT
                raise DeviceError(0, "safety ZERO = 0: re-home the arm (recover(define_home=True))",
                                  device="safety")
            await self.define_position(self.cfg.home)
        else:
            await self._check_definition()
        await self._finish_start()

    async def _check_definition(self) -> None:
        # directed, blocking reads: a cycle's short window could miss a late reply and so
        # skip the check for that puck
        got = {n: await self.client.get_position(n) for n in ARM}
        lost = [n for i, n in enumerate(ARM) if self.book.good[i]
                and abs(wrap22(got[n] - self.book.counts[i])) > self.cfg.max_jump_counts]
        if lost:
            self.state = DriverState.FAULT
            raise DeviceError(len(lost), f"pucks {lost} lost their position: re-home the arm "
                                         "(recover(define_home=True) with the arm at home)", device="bus")
        for n in ARM:
            self.stats.consecutive_missed[n] = 0

    async def wait_active(self, timeout: float | None = None) -> None:
        """Until the safety puck is ACTIVE (polls MODE every 50 ms). Keep cycling meanwhile:
        the heartbeat needs the position traffic."""
        start = self.clock.now()
        while self.safety_mode != SafetyMode.ACTIVE:
            if timeout is not None and self.clock.now() - start > timeout:
                raise LinkTimeout(f"safety puck not ACTIVE within {timeout} s")
            value = await self.client.try_get(SAFETY_ID, "MODE", 0.05)
            if value is not None:
                self._mode(value)
            if not self.active:
                await self._sleep(0.05)

    async def aclose(self) -> None:
        self._cancel_poll()
        await self.client.aclose()
        self.state = DriverState.OFF


def _wake(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)
