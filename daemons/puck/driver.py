"""The host-side WAM puck driver: libbarrett's start-up and control cycle over any CanLink.

Start-up (:meth:`PuckDriver.start`, reference §4.2-§4.4):

1. enumerate ids 1..31 (GET STAT, ``probe_window_s`` each); GET ROLE, VERS, STAT of each;
2. safety defaults: SET DEF = id, SET LOAD = id, GET STAT for VL1, VL2, TL1, TL2;
3. wait for the safety puck's IDLE (GET MODE every ``idle_poll_s``; an ACTIVE safety puck
   is asked to go IDLE); GET ZERO;
4. wake the pucks in monitor (SET STAT = 2, 10 ms apart, 1 s settle, verify STAT = 2;
   retried), then GET VERS/STAT again to pick each puck's property table;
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
* a puck silent (or rejected) for ``max_missed_cycles`` cycles in a row: diagnose --
  safety MODE = ESTOP → :class:`SafetyFault` (state ESTOP); that puck in monitor →
  :class:`DeviceError` (reset); nothing answers → :class:`LinkTimeout` (bus silent);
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
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from daemons.puck.client import PuckClient
from daemons.puck.config import CycleStats, DriverConfig
from daemons.puck.cycle import PositionBook
from wamcell.clock import Clock
from wamcell.errors import ControlError, DeviceError, LinkTimeout, ProtocolError, SafetyFault, WamcellError
from wamcell.links.base import CanLink
from wamcell.protocols.puck import PositionReply, make_get, make_wam_torques, wrap22
from wamcell.protocols.puck.properties import SAFETY, Kind, effective_kind, property_table
from wamcell.protocols.puck.states import SafetyMode, Stat
from wamcell.transmission import Transmission, transmission

ARM = (1, 2, 3, 4, 5, 6, 7)
SAFETY_ID = 10


class DriverState(StrEnum):
    OFF = "off"
    STARTING = "starting"
    READY = "ready"        #: cycles may run
    ESTOP = "estop"
    FAULT = "fault"


@dataclass(frozen=True)
class PuckInfo:
    node: int
    role: int
    vers: int
    stat: int

    @property
    def kind(self) -> Kind:
        return effective_kind(self.role, self.stat)


class PuckDriver:
    """One WAM's pucks over ``link`` on ``clock``. Not thread-safe; one task drives it."""

    def __init__(self, link: CanLink, clock: Clock, config: DriverConfig | None = None) -> None:
        self.cfg = config or DriverConfig()
        self.clock = clock
        self.client = PuckClient(link, clock, reply_timeout=self.cfg.reply_timeout_s,
                                 retries=self.cfg.retries)
        self.client.on_position = self._collect
        self.pucks: dict[int, PuckInfo] = {}
        self.transmission: Transmission = transmission(self.cfg.arm)
        self.arm = self.cfg.arm
        self.state = DriverState.OFF
        self.safety_mode: SafetyMode | None = None
        self.safety_limits: dict[str, int] = {}
        self.stats = CycleStats()
        self.events: list[tuple[float, str]] = []
        self.book = PositionBook(ARM, self.cfg, self.stats)
        self._pt = np.zeros(7)
        self._get_p = make_get(4, 48, group=True)
        self._got: dict[int, int] = {}
        self._t_last = 0.0
        self._collecting = False
        self._done = asyncio.Event()
        self._poll: asyncio.Future[int] | None = None

    # --- helpers ---------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        self.events.append((self.clock.now(), text))

    async def _sleep(self, dt: float) -> None:
        await self.clock.sleep_until(self.clock.now() + dt)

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

    async def enumerate(self) -> dict[int, PuckInfo]:
        """Probe ids 1..31 (libbarrett ``enumerate``); identify every puck that answered."""
        present = []
        for node in range(1, 32):
            if await self.client.try_get(node, "STAT", self.cfg.probe_window_s) is not None:
                present.append(node)
        self.pucks = {n: await self._identify(n) for n in present}
        return self.pucks

    async def _identify(self, node: int) -> PuckInfo:
        self.client.tables.pop(node, None)
        role = await self.client.get(node, "ROLE")
        vers = await self.client.get(node, "VERS")
        stat = await self.client.get(node, "STAT")
        info = PuckInfo(node, role, vers, stat)
        try:
            kind = info.kind
            table = property_table(kind, vers if kind in (Kind.MOTOR, Kind.SAFETY) else 0)
        except ProtocolError as e:
            raise DeviceError(vers, f"unsupported firmware: {e}", device=f"puck{node}") from e
        self.client.tables[node] = table
        return info

    async def _enumerate_arm(self) -> None:
        needed = {*ARM, SAFETY_ID}
        for _ in range(max(1, self.cfg.enumerate_attempts)):
            await self.enumerate()
            if needed <= self.pucks.keys():
                return
        missing = sorted(needed - self.pucks.keys())
        raise DeviceError(len(missing), f"pucks {missing} did not answer the enumeration", device="bus")

    async def _safety_defaults(self) -> None:
        for name in ("VL1", "VL2", "TL1", "TL2"):  # libbarrett setDefaultSafetyLimits
            pid = SAFETY.id_of(name)
            await self.client.set(SAFETY_ID, "DEF", pid)
            await self.client.set(SAFETY_ID, "LOAD", pid)
            await self.client.get(SAFETY_ID, "STAT")
        self.safety_limits = {n: await self.client.get(SAFETY_ID, n) for n in ("VL1", "VL2", "TL1", "TL2")}

    async def _wait_idle(self) -> None:
        start = self.clock.now()
        while True:
            mode = self._mode(await self.client.get(SAFETY_ID, "MODE"))
            if mode == SafetyMode.IDLE:
                return
            if mode == SafetyMode.ACTIVE:
                await self.client.set(SAFETY_ID, "MODE", SafetyMode.IDLE)  # allowed: towards safety
            timeout = self.cfg.idle_timeout_s
            if 0 <= timeout < self.clock.now() - start:
                raise SafetyFault(int(mode), f"safety puck still {mode.name} after {timeout} s",
                                  device="safety")
            await self._sleep(self.cfg.idle_poll_s)

    def _mode(self, value: int) -> SafetyMode:
        try:
            mode = SafetyMode(value)
        except ValueError:
            raise DeviceError(value, f"safety MODE {value} is not 0..2", device="safety") from None
        if mode != self.safety_mode:
            if self.safety_mode == SafetyMode.ACTIVE:
                self.stats.safety_faults += 1
            self._event(f"safety {mode.name}")
            self.safety_mode = mode
        return mode

    async def _wake_monitor_pucks(self) -> None:
        pending = [n for n, p in self.pucks.items() if p.stat == Stat.RESET and n != SAFETY_ID]
        if not pending:
            return
        for _ in range(max(1, self.cfg.retries)):
            for n in pending:
                await self.client.set(n, "STAT", Stat.READY)
                await self._sleep(self.cfg.wake_gap_s)
            await self._sleep(self.cfg.wake_settle_s)
            pending = [n for n in pending
                       if await self.client.try_get(n, "STAT", self.cfg.wake_verify_s) != Stat.READY]
            if not pending:
                break
        if pending:
            raise DeviceError(len(pending), f"failed to wake pucks {pending}", device="bus")
        for n, p in list(self.pucks.items()):
            if p.stat == Stat.RESET:
                self.pucks[n] = await self._identify(n)

    async def _identify_arm(self) -> None:
        poles = await self.client.get(7, "POLES")
        arm = {6: "wam7w", 8: "wam7g"}.get(poles)
        if arm is None:
            raise DeviceError(poles, f"puck 7 has POLES = {poles}: neither wrist (6) nor gimbals (8)",
                              device="puck7")
        if arm != self.cfg.arm:
            self._event(f"arm is {arm}, configured {self.cfg.arm}: using {arm}")
        self.arm = arm
        ids = {(self.client.table(n).id_of("P"), self.client.table(n).id_of("T")) for n in ARM}
        if len(ids) != 1:
            raise DeviceError(0, f"arm pucks disagree on the P/T property ids: {sorted(ids)}", device="bus")

    async def _read_units(self) -> None:
        cts = [await self.client.get(n, "CTS") for n in ARM]
        ipnm = [await self.client.get(n, "IPNM") for n in ARM]
        if min(cts) <= 0 or min(ipnm) <= 0:
            raise DeviceError(0, f"bad units: CTS {cts}, IPNM {ipnm}", device="bus")
        self.transmission = transmission(self.arm, cts=cts, ipnm=ipnm)

    async def _mode_zero(self) -> None:
        await self.client.set(4, "MODE", 0, group=True)
        for _ in range(max(1, self.cfg.retries)):
            wrong = [n for n in ARM if await self.client.get(n, "MODE") != 0]
            if not wrong:
                return
            for n in wrong:
                await self.client.set(n, "MODE", 0)
        raise DeviceError(0, f"pucks {wrong} refuse MODE = 0", device="bus")

    async def define_position(self, q: Sequence[float]) -> None:
        """definePosition: SET IFAULT, SET P = floor(j2pp·q) per puck (verified), SET ZERO = 1."""
        target = self.transmission.joints_to_counts(q)
        await self.client.set(SAFETY_ID, "IFAULT", self.cfg.ifault)
        for n, c in zip(ARM, target, strict=True):
            for _ in range(max(1, self.cfg.retries)):
                await self.client.set(n, "P", c)
                try:
                    got = await self.client.get_position(n)
                except LinkTimeout:
                    continue
                if abs(wrap22(got - c)) <= self.cfg.define_tolerance_counts:
                    break
            else:
                raise DeviceError(c, f"puck {n} did not take P = {c}", device=f"puck{n}")
        await self._set_zero()
        self.book.define(target)  # no jump check against the old definition
        self._event(f"position defined at {list(q)}")

    async def _arm_safety(self) -> None:
        await self.client.set(SAFETY_ID, "IFAULT", self.cfg.ifault)
        await self._set_zero()

    async def _set_zero(self) -> None:
        for _ in range(max(1, self.cfg.retries)):
            await self.client.set(SAFETY_ID, "ZERO", 1)
            if await self.client.get(SAFETY_ID, "ZERO") == 1:
                return
        raise DeviceError(0, "the safety puck does not take ZERO = 1", device="safety")

    # --- the control cycle -----------------------------------------------------------------
    def _collect(self, reply: PositionReply, t: float) -> bool:
        if not self._collecting or reply.sender not in ARM:
            return False
        if reply.sender in self._got:
            self.stats.duplicates += 1
        self._got[reply.sender] = reply.position
        if len(self._got) == len(ARM):
            self._t_last = t
            self._done.set()
        return True

    async def _exchange(self) -> tuple[dict[int, int], float | None]:
        """GET P to group 4 and collect the replies: (puck → counts, latency if complete)."""
        self._got = {}
        self._done.clear()
        self._collecting = True
        t0 = self.clock.now()
        try:
            await self.client.send(self._get_p)
            async with asyncio.timeout(self.cfg.cycle_timeout_s):
                await self._done.wait()
        except TimeoutError:
            pass
        finally:
            self._collecting = False
        return self._got, (self._t_last - t0 if self._done.is_set() else None)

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
        if tau.shape != (7,) or not np.all(np.isfinite(tau)):
            raise ControlError(f"joint torques must be 7 finite values, got {tau!r}")
        got, latency = await self._exchange()
        active = self.safety_mode == SafetyMode.ACTIVE
        self._pt = self.transmission.puck_torques(tau) if active else np.zeros(7)
        self.book.update(got, latency, self._pt.tolist())
        st, cl = self.stats, self.client
        st.stale, st.bad_frames, st.broadcasts = cl.stale, cl.bad_frames, cl.broadcasts
        for frame in make_wam_torques(list(self._pt)):
            await self.client.send(frame)
        polls = self.cfg.safety_poll_cycles
        if polls and self.stats.cycles % polls == 0:
            await self._poll_safety()
        if self.book.silent():
            await self._diagnose()
        return self.q

    async def _poll_safety(self) -> None:
        self._cancel_poll()
        fut = await self.client.request(SAFETY_ID, "MODE")
        self._poll = fut

        def done(f: asyncio.Future[int]) -> None:
            if not f.cancelled() and f.exception() is None:
                try:
                    self._mode(f.result())
                except DeviceError:
                    self.client.bad_frames += 1

        fut.add_done_callback(done)

    def _cancel_poll(self) -> None:
        if self._poll is not None and not self._poll.done():
            self._poll.cancel()
        self._poll = None

    async def _diagnose(self) -> None:
        silent = self.book.silent()
        self._cancel_poll()
        mode = await self.client.try_get(SAFETY_ID, "MODE", 0.05)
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
            stat = await self.client.try_get(n, "STAT", 0.05)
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
        got, _ = await self._exchange()
        lost = [n for i, n in enumerate(ARM) if n in got and self.book.good[i]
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
