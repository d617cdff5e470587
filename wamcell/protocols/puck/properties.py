"""Property tables: name ↔ wire id per puck kind and firmware version (reference §2.4-§2.6).

A :class:`PropertyTable` is an immutable value built once from :mod:`property_data`; pick one
with :func:`property_table` from the puck's effective kind (:func:`effective_kind`, from
ROLE and STAT) and VERS, exactly as libbarrett does. Lookup of a name that is not in the
table raises :class:`ProtocolError` *before* anything is sent, as libbarrett does.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import Final

from wamcell.errors import ProtocolError
from wamcell.protocols.puck import property_data as data
from wamcell.protocols.puck.states import ROLE_MASK, Role, Stat


class Kind(StrEnum):
    """Effective puck type: selects the table family."""

    MOTOR = "motor"
    SAFETY = "safety"
    FORCE_TORQUE = "ft"
    MONITOR = "monitor"
    UNKNOWN = "unknown"


class Access(StrEnum):
    RW = "rw"
    RO = "ro"   #: a SET is ignored by the emulated puck
    WO = "wo"   #: a command; a GET is not answered


@dataclass(frozen=True, slots=True)
class Property:
    """One firmware variable: wire ``id`` (GET byte; SET byte = id | 0x80), width in bits."""

    id: int
    name: str
    width: int
    access: Access
    unit: str
    description: str

    @property
    def dlc(self) -> int:
        """DLC of a reply carrying this property (4 for 16-bit, 6 for 32-bit)."""
        return 4 if self.width == 16 else 6

    @property
    def readable(self) -> bool:
        return self.access is not Access.WO

    @property
    def writable(self) -> bool:
        return self.access is not Access.RO


@dataclass(frozen=True)
class PropertyTable:
    """The ids one puck kind understands in firmware versions ``vers_min..vers_max``."""

    kind: Kind
    vers_min: int
    vers_max: int | None
    by_id: Mapping[int, Property]
    by_name: Mapping[str, Property] = field(repr=False)

    @property
    def label(self) -> str:
        if self.kind in (Kind.MONITOR, Kind.FORCE_TORQUE, Kind.UNKNOWN):
            return self.kind.value
        hi = f"-{self.vers_max}" if self.vers_max is not None else "+"
        return f"{self.kind.value} VERS {self.vers_min}{hi}"

    def __iter__(self) -> Iterator[Property]:
        return iter(self.by_id.values())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and _canon(name) in self.by_name

    def get(self, prop_id: int) -> Property | None:
        """The property with wire id ``prop_id``, or ``None`` (unknown or high-word id)."""
        return self.by_id.get(prop_id)

    def prop(self, name: str) -> Property:
        """The property called ``name`` (case-insensitive, synonyms allowed)."""
        try:
            return self.by_name[_canon(name)]
        except KeyError:
            raise ProtocolError(f"property {name!r} is not in the {self.label} table") from None

    def id_of(self, name: str) -> int:
        return self.prop(name).id

    def name_of(self, prop_id: int) -> str:
        """Name of ``prop_id``, or ``prop<id>`` if this table does not have it."""
        p = self.by_id.get(prop_id)
        return p.name if p is not None else f"prop{prop_id}"


def _canon(name: str) -> str:
    up = name.strip().upper()
    return data.SYNONYMS.get(up, up)


def _build(kind: Kind, lo: int, hi: int | None, rows: tuple[data.Row, ...]) -> PropertyTable:
    by_id = {r[0]: Property(r[0], r[1], r[2], Access(r[3]), r[4], r[5]) for r in rows}
    if len(by_id) != len(rows):
        raise AssertionError(f"duplicate ids in the {kind} table")  # pragma: no cover - data bug
    by_name = {p.name: p for p in by_id.values()}
    return PropertyTable(kind, lo, hi, MappingProxyType(by_id), MappingProxyType(by_name))


def _motor_rows(max_id: int, id108: data.Row | None) -> tuple[data.Row, ...]:
    rows = [r for r in data.COMMON + data.MOTOR_175 if r[0] <= max_id and r[0] != 108]
    if id108 is not None:
        rows.append(id108)
    return tuple(rows)


_IHIT = next(r for r in data.MOTOR_175 if r[0] == 108)

#: Every tabulated version range (reference §2.6 "Notes on the table").
TABLES: Final[tuple[PropertyTable, ...]] = (
    _build(Kind.MOTOR, 175, None, _motor_rows(108, _IHIT)),
    _build(Kind.MOTOR, 168, 174, _motor_rows(108, data.ITOR)),
    _build(Kind.MOTOR, 145, 167, _motor_rows(107, None)),
    _build(Kind.MOTOR, 142, 144, _motor_rows(106, None)),
    _build(Kind.MOTOR, 132, 141, _motor_rows(105, None)),
    _build(Kind.SAFETY, 61, None, data.COMMON + data.SAFETY_61),
    _build(Kind.FORCE_TORQUE, 0, None, data.COMMON + data.FORCE_TORQUE),
    _build(Kind.MONITOR, 0, None, data.MONITOR),
    _build(Kind.UNKNOWN, 0, None, data.COMMON[:8]),
)

#: The modern tables most callers want.
MOTOR: Final = TABLES[0]
SAFETY: Final = TABLES[5]
FORCE_TORQUE: Final = TABLES[6]
MONITOR: Final = TABLES[7]
UNKNOWN: Final = TABLES[8]

#: Fixed ids, valid in every table (enumeration probes with STAT).
VERS: Final = 0
ROLE: Final = 1
STAT: Final = 5


def property_table(kind: Kind, vers: int = 0) -> PropertyTable:
    """The table libbarrett would use for a puck of ``kind`` running firmware ``vers``.

    Monitor, F/T and Unknown have one table each (``vers`` ignored). Raises
    :class:`ProtocolError` for a motor or safety version outside the tabulated ranges.
    """
    for t in TABLES:
        if t.kind is not kind:
            continue
        if kind in (Kind.MONITOR, Kind.FORCE_TORQUE, Kind.UNKNOWN):
            return t
        if t.vers_min <= vers and (t.vers_max is None or vers <= t.vers_max):
            return t
    ranges = ", ".join(t.label for t in TABLES if t.kind is kind)
    raise ProtocolError(f"no {kind.value} property table for VERS {vers} (have: {ranges})")


_ROLE_KIND: Final = {
    Role.TATER: Kind.MOTOR, Role.WRAPTOR: Kind.MOTOR, Role.BHAND: Kind.MOTOR,
    Role.SAFETY: Kind.SAFETY, Role.FORCE: Kind.FORCE_TORQUE,
}


def role_kind(role: int) -> Kind:
    """Kind from ROLE alone (``ROLE & 0x1F``); unlisted roles are UNKNOWN."""
    low = role & ROLE_MASK
    try:
        return _ROLE_KIND[Role(low)]
    except (ValueError, KeyError):
        return Kind.UNKNOWN


def effective_kind(role: int, stat: int) -> Kind:
    """libbarrett's effective type: STAT 0 → MONITOR, STAT 2 → from ROLE, else an error."""
    if stat == Stat.RESET:
        return Kind.MONITOR
    if stat == Stat.READY:
        return role_kind(role)
    raise ProtocolError(f"bad STAT value {stat} (expected 0 RESET or 2 READY)")


def default_table_for_node(node: int) -> PropertyTable:
    """The modern table a node id normally uses (for decoding traffic by hand)."""
    if node == 10:
        return SAFETY
    if node == 8:
        return FORCE_TORQUE
    return MOTOR
