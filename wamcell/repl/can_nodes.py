"""What the CAN console knows about the nodes on the bus, and how it names things.

Firmware-aware ids: a property name is resolved in the table of the puck it goes to, chosen
as libbarrett does from ROLE, STAT and VERS read from that puck (``effective_kind`` then
``property_table``). ROLE (1), VERS (0) and STAT (5) have fixed ids, so they can be read
before the table is known. The console caches what it read per node and forgets it when the
node's state may have changed (wake, SET STAT, E-stop, enumerate).

Groups: the console assumes libbarrett's memberships (reference §1.4) to know whom a group
request reaches; a group's table is that of its known members, which must agree.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

from wamcell.errors import ProtocolError
from wamcell.protocols.puck import (
    Kind,
    MotorMode,
    PropertyTable,
    Role,
    RoleOption,
    SafetyMode,
    Stat,
    decode_pen,
    effective_kind,
    parse_target,
    property_table,
)
from wamcell.protocols.puck.properties import MOTOR, default_table_for_node

#: node aliases people type instead of numbers
ALIASES: Final = MappingProxyType({"safety": 10, "ft": 8, "host": 0})

#: group -> member node ids as libbarrett sets them up (reference §1.4; group 0 = all but 10)
GROUP_MEMBERS: Final = MappingProxyType({
    0: (1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13, 14),
    1: (1, 2, 3, 4),
    2: (5, 6, 7),
    4: (1, 2, 3, 4, 5, 6, 7),
    5: (11, 12, 13, 14),
})


@dataclass(frozen=True, slots=True)
class Target:
    """Where a request goes: node ``number`` or group ``number``."""

    number: int
    group: bool

    def __str__(self) -> str:
        return f"g{self.number}" if self.group else node_name(self.number)


def parse_node(text: str) -> Target:
    """``3``, ``0x0A``, ``g4``, ``safety`` or ``ft``; raises :class:`ProtocolError`."""
    alias = ALIASES.get(text.strip().lower())
    if alias is not None:
        return Target(alias, False)
    number, group = parse_target(text)
    if not group and number == 0:
        raise ProtocolError("node 0 is the host itself")
    return Target(number, group)


def node_name(node: int) -> str:
    return {0: "host", 8: "ft", 10: "safety"}.get(node, f"puck{node}")


@dataclass(frozen=True, slots=True)
class NodeInfo:
    """What one node told us: ROLE, STAT, VERS (``None`` = not read yet)."""

    role: int | None = None
    stat: int | None = None
    vers: int | None = None

    @property
    def complete(self) -> bool:
        return None not in (self.role, self.stat, self.vers)

    def table(self) -> PropertyTable:
        """The property table libbarrett would use for this node (needs ROLE, STAT, VERS)."""
        if self.role is None or self.stat is None or self.vers is None:
            raise ProtocolError("ROLE, STAT and VERS must be read before choosing a table")
        kind = effective_kind(self.role, self.stat)
        return property_table(kind, 0 if kind in (Kind.MONITOR, Kind.FORCE_TORQUE) else self.vers)


def group_table(group: int, known: dict[int, NodeInfo], prop: str) -> PropertyTable:
    """The table for a group request naming ``prop``: its known members' tables, which must
    give ``prop`` the same id (libbarrett checks the same), or the modern motor table."""
    nodes = [n for n in GROUP_MEMBERS.get(group, ()) if n in known and known[n].complete]
    if not nodes:
        return MOTOR
    tables = {n: known[n].table() for n in nodes}
    lacking = [n for n, t in tables.items() if prop not in t]
    if lacking:
        who = ", ".join(f"{node_name(n)} ({tables[n].label})" for n in lacking)
        raise ProtocolError(f"property {prop!r} is not in the table of {who} (group {group})")
    if len({t.id_of(prop) for t in tables.values()}) != 1:
        labels = ", ".join(sorted({t.label for t in tables.values()}))
        raise ProtocolError(f"members of group {group} give property {prop!r} different ids ({labels})")
    return next(iter(tables.values()))


def table_for(target: Target, known: dict[int, NodeInfo], prop: str) -> PropertyTable:
    """The table in which ``prop`` is looked up for ``target``."""
    if target.group:
        return group_table(target.number, known, prop)
    info = known.get(target.number)
    if info is not None and info.complete:
        return info.table()
    return default_table_for_node(target.number)


def members(target: Target, present: Iterable[int]) -> tuple[int, ...]:
    """Nodes expected to answer a request to ``target`` (groups: present members only)."""
    if not target.group:
        return (target.number,)
    here = set(present)
    return tuple(n for n in GROUP_MEMBERS.get(target.number, ()) if n in here)


def value_text(table: PropertyTable, name: str, value: int) -> str:
    """A property value as people read it: ``2 (READY)``, ``45 (VL1)`` for DEF/LOAD/SAVE."""
    label = _label(table.kind, name, value)
    if name in ("SAVE", "LOAD", "DEF"):
        label = "all" if value == -1 else table.name_of(value)
    return f"{value} ({label})" if label else str(value)


def _label(kind: Kind, name: str, value: int) -> str:
    try:
        if name == "STAT":
            return Stat(value).name
        if name == "MODE" and kind is Kind.SAFETY:
            return SafetyMode(value).name
        if name == "MODE" and kind is Kind.MOTOR:
            return MotorMode(value).name
        if name == "ROLE":
            return role_text(value)
        if name == "PEN" and kind is Kind.SAFETY:
            return str(decode_pen(value))
    except (ValueError, ProtocolError):
        return "invalid"
    return ""


def role_text(role: int) -> str:
    """``TATER`` or ``TATER+MAGENC_SERIAL`` (ROLE low 5 bits plus option bits)."""
    try:
        base = Role(role & 0x1F).name
    except ValueError:
        base = f"role{role & 0x1F}"
    options = [o.name for o in RoleOption if role & o and o.name]
    return "+".join([base, *options])


def parse_value(table: PropertyTable, name: str, text: str) -> int:
    """A SET value: an integer (``5204``, ``0x1454``), a STAT/MODE name (``READY``,
    ``TORQUE``) or, for SAVE/LOAD/DEF, a property name (``VL1``). Raises ProtocolError."""
    try:
        return int(text, 0)
    except ValueError:
        pass
    named = named_values(table, name)
    key = text.strip().upper()
    if key in named:
        return named[key]
    if name in ("SAVE", "LOAD", "DEF") and key in table:
        return table.id_of(key)
    choices = f" (or one of {', '.join(named)})" if named else ""
    raise ProtocolError(f"{text!r} is not an integer value for {name}{choices}")


def named_values(table: PropertyTable, name: str) -> dict[str, int]:
    """Enum names accepted as SET values (STAT, MODE) for this table's kind."""
    if name == "STAT":
        return {s.name: int(s) for s in Stat}
    if name == "MODE" and table.kind is Kind.SAFETY:
        return {s.name: int(s) for s in SafetyMode}
    if name == "MODE":
        return {s.name: int(s) for s in MotorMode}
    return {}
