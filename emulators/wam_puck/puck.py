"""The behaviour every emulated puck shares: monitor vs main firmware, GET/SET, SAVE/LOAD/DEF.

A puck is the *device role* of :mod:`wamcell.protocols.puck` (STYLE 4). It never raises on
bus input: anything it cannot serve becomes silence on the wire. Choices for the
reference's open questions (§8):

* Q2 -- a GET of an unknown id, of a write-only property (SAVE, LOAD, DEF, FIND, CMD) or of a
  32-bit high-word id is **not answered** (the host would time out; an unexpected reply
  would instead sit in libbarrett's per-id FIFO and break the next GET). A SET of an unknown
  or read-only property is ignored.
* Q3 -- widths follow :mod:`wamcell.protocols.puck.property_data`: 32-bit properties reply
  with DLC 6, all others with DLC 4.
* Q10 -- in monitor firmware the puck answers every readable property of the monitor table
  (VERS, ROLE, SN, ID, ERROR, STAT, ADDR, VALUE, LOCK), not only STAT and VERS.
* Q12 -- after SET STAT = 2 the puck is silent for ``wake_time_s`` (it drops off the bus
  while the main firmware starts), then answers READY with its main-firmware table.
* SET STAT = 0 in main firmware reboots into monitor.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol

from emulators.wam_puck.config import FaultConfig
from emulators.wam_puck.store import PropertyStore
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import messages as msg
from wamcell.protocols.puck.packed import TorqueCommand
from wamcell.protocols.puck.properties import MONITOR, Kind, PropertyTable, property_table
from wamcell.protocols.puck.states import Stat

_ID_VALUED = ("SAVE", "LOAD", "DEF")


class BusContext(Protocol):
    """What a puck may ask of the bus it sits on."""

    def now(self) -> float: ...

    def call_later(self, delay: float, fn: Callable[[], None]) -> None: ...

    def fault(self, kind: str, node: int) -> FaultConfig | None: ...


class Puck:
    """Base class: a property store behind the monitor and main-firmware tables."""

    main_kind: Kind = Kind.MOTOR
    #: whether GETs and SETs sent to one of its groups are answered/obeyed (the safety puck
    #: only *listens* to its groups: reference §7.3)
    obeys_groups: bool = True

    def __init__(self, node: int, ctx: BusContext, defaults: Mapping[str, int], *, main_vers: int,
                 monitor_vers: int, wake_time_s: float, starts_in_monitor: bool = True) -> None:
        self.node = node
        self.ctx = ctx
        self.main_vers = main_vers
        self.monitor_vers = monitor_vers
        self.wake_time_s = wake_time_s
        self.main_table: PropertyTable = property_table(self.main_kind, main_vers)
        widths = {p.name: p.width for p in MONITOR} | {p.name: p.width for p in self.main_table}
        self.store = PropertyStore(defaults, widths)
        self.stat = Stat.RESET if starts_in_monitor else Stat.READY
        self.waking = False
        self._groups: frozenset[int] = frozenset()
        self._groups_version = -1
        self.gets = 0
        self.sets = 0

    # --- state -------------------------------------------------------------------------
    @property
    def table(self) -> PropertyTable:
        return self.main_table if self.stat == Stat.READY else MONITOR

    @property
    def groups(self) -> frozenset[int]:
        """GRPA/B/C (cached until the store changes)."""
        if self._groups_version != self.store.version:
            self._groups = frozenset((self.store["GRPA"], self.store["GRPB"], self.store["GRPC"]))
            self._groups_version = self.store.version
        return self._groups

    @property
    def silent(self) -> bool:
        return self.waking

    def listens(self, dest: int, group: bool) -> bool:
        return dest in self.groups if group else dest == self.node

    def reboot_to_monitor(self) -> None:
        """Power-up / E-stop / reset: monitor firmware, RAM from EEPROM."""
        self.stat = Stat.RESET
        self.waking = False
        self.store.power_cycle()

    def _wake(self) -> None:
        self.waking = True

        def done() -> None:
            if self.waking:
                self.waking = False
                self.stat = Stat.READY
                self.on_ready()

        self.ctx.call_later(self.wake_time_s, done)

    def on_ready(self) -> None:
        """Hook: main firmware has started."""

    # --- requests ----------------------------------------------------------------------
    def on_get(self, prop_id: int) -> list[CanFrame]:
        """Replies to a GET (empty = silence)."""
        if self.silent:
            return []
        self.gets += 1
        p = self.table.get(prop_id)
        if p is None or not p.readable:
            return []
        special = self.reply(p.name)
        if special is not None:
            return special
        value = self.read(p.name)
        return [msg.make_reply(self.node, p.id, msg.wrap(value, p.width), width=p.width)]

    def on_set(self, prop_id: int, value: int) -> None:
        if self.silent:
            return
        self.sets += 1
        p = self.table.get(prop_id)
        if p is None:
            return
        if p.name in _ID_VALUED:
            self._store_op(p.name, value)
        elif p.name == "STAT":
            self._set_stat(value)
        elif p.writable and not self.write(p.name, value):
            self.store[p.name] = value

    def _set_stat(self, value: int) -> None:
        if self.stat == Stat.RESET and value == Stat.READY:
            self._wake()
        elif self.stat == Stat.READY and value == Stat.RESET:
            self.reboot_to_monitor()

    def _store_op(self, op: str, target: int) -> None:
        if target == -1:
            names = [p.name for p in self.table]
        else:
            p = self.table.get(target)
            if p is None:
                return
            names = [p.name]
        {"SAVE": self.store.save, "LOAD": self.store.load, "DEF": self.store.reset}[op](names)
        self.after_store_op(names)

    def after_store_op(self, names: list[str]) -> None:
        """Hook: properties changed by LOAD/DEF."""

    def on_torques(self, cmd: TorqueCommand) -> None:
        """Packed torques addressed to one of this puck's groups (default: ignored)."""

    def overhear(self, frame: CanFrame) -> None:
        """A puck-to-group frame on one of this puck's groups (default: ignored)."""

    # --- hooks for subclasses ------------------------------------------------------------
    def read(self, name: str) -> int:
        if name == "STAT":
            return int(self.stat)
        if name == "VERS":
            if self.stat != Stat.READY:
                return self.monitor_vers
            wrong = self.ctx.fault("wrong_vers", self.node)
            return int(wrong.value) if wrong is not None else self.main_vers
        return self.store[name]

    def write(self, name: str, value: int) -> bool:
        """Handle a SET of ``name``; return False to store it plainly."""
        return False

    def reply(self, name: str) -> list[CanFrame] | None:
        """Frames for a GET of ``name`` that is not a plain group-6 reply (None = plain)."""
        return None

    def state(self) -> dict[str, object]:
        return {"node": self.node, "stat": self.stat.name, "waking": self.waking,
                "vers": self.read("VERS") if not self.waking else None}
