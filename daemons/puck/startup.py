"""The start-up steps of the puck driver (reference §4.2-§4.4), one coroutine each.

:class:`StartupSteps` holds the state they share; :class:`daemons.puck.driver.PuckDriver`
composes them into ``start()`` and ``recover()`` and adds the control cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

from daemons.puck.client import PuckClient
from daemons.puck.config import CycleStats, DriverConfig
from daemons.puck.cycle import PositionBook
from wamcell.clock import Clock
from wamcell.errors import DeviceError, LinkTimeout, ProtocolError, SafetyFault
from wamcell.links.base import CanLink
from wamcell.protocols.puck import wrap22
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

class StartupSteps:
    """Shared state of one WAM's pucks and the start-up steps over it."""

    def __init__(self, link: CanLink, clock: Clock, config: DriverConfig | None = None) -> None:
        self.cfg = config or DriverConfig()
        self.clock = clock
        self.client = PuckClient(link, clock, reply_timeout=self.cfg.reply_timeout_s,
                                 retries=self.cfg.retries)
        self.pucks: dict[int, PuckInfo] = {}
        self.transmission: Transmission = transmission(self.cfg.arm)
        self.arm = self.cfg.arm
        self.state = DriverState.OFF
        self.safety_mode: SafetyMode | None = None
        self.safety_limits: dict[str, int] = {}
        self.stats = CycleStats()
        self.events: list[tuple[float, str]] = []
        self.book = PositionBook(ARM, self.cfg, self.stats)

    # --- helpers ---------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        self.events.append((self.clock.now(), text))

    async def _sleep(self, dt: float) -> None:
        await self.clock.sleep_until(self.clock.now() + dt)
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
        """One enumeration pass, then the arm pucks it missed are asked again, each with the
        blocking ``reply_timeout_s`` (``enumerate_attempts - 1`` times): libbarrett counts a
        puck whose STAT reply misses the 1 ms window as absent; a late reply (a loaded host,
        a slow puck) should not end the start-up of a puck the arm needs."""
        needed = {*ARM, SAFETY_ID}
        await self.enumerate()
        for _ in range(max(1, self.cfg.enumerate_attempts) - 1):
            for n in sorted(needed - self.pucks.keys()):
                if await self.client.try_get(n, "STAT", self.cfg.reply_timeout_s) is not None:
                    self.pucks[n] = await self._identify(n)
        missing = sorted(needed - self.pucks.keys())
        if missing:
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
            pending = [n for n in pending if not await self._awake(n)]
            if not pending:
                break
        if pending:
            raise DeviceError(len(pending), f"failed to wake pucks {pending}", device="bus")
        for n, p in list(self.pucks.items()):
            if p.stat == Stat.RESET:
                self.pucks[n] = await self._identify(n)

    async def _awake(self, node: int) -> bool:
        """Whether ``node`` reads STAT = READY after its wake settle time.

        libbarrett reads STAT once with a 50 ms window and throws if it is not 2. We poll
        (``wake_verify_s`` per GET) for up to ``wake_timeout_s`` while the puck is silent --
        still booting (a real puck may take longer than the 1 s settle, reference §8 Q12), or
        its reply is late on a loaded host (a late reply answers the next GET: replies match
        by sender and property). A puck answering in monitor (STAT 0) lost its wake command:
        False at once, and the caller wakes it again.
        """
        deadline = self.clock.now() + self.cfg.wake_timeout_s
        while True:
            stat = await self.client.try_get(node, "STAT", self.cfg.wake_verify_s)
            if stat is not None:
                return stat == Stat.READY
            if self.clock.now() >= deadline:
                return False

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
