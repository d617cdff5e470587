"""The puck protocol as a DBC file, generated from the same property tables as the codec.

``wam_puck.dbc`` (shipped beside this module) is :func:`generate_dbc` with the default
firmware (motor VERS >= 175, safety VERS >= 61); ``python -m wamcell.protocols.puck.dbc
--check`` fails when the shipped file differs from what the tables give (the tests run the
same check), ``--write`` regenerates it, ``--motor-vers N`` prints another firmware's file.

What is in it (reference sections in brackets):

* host -> node n (id n) and host -> group g (``0x400 | g``): multiplexed on byte 0, the
  property byte [§2.1, §2.2]; multiplexer value ``id`` is a GET (no data), ``id | 0x80`` a
  SET with the little-endian value from byte 2, named by the property and as wide as it;
* host -> groups 1, 2 and 5 with byte 0 = ``0xAA`` (T | 0x80): the packed torques, four
  14-bit big-endian slots T1..T4 [§3.2];
* puck n -> group 6 (``0x406 | n << 5``): property replies multiplexed on byte 0, each value
  as wide as the firmware variable (16-bit in bytes 2..3, 32-bit in bytes 2..5) [§2.3];
* puck n -> groups 3 and 7: the packed 22-bit big-endian positions, with the secondary
  encoder in bytes 3..5 of the DLC-6 form [§3.1];
* the F/T sensor's force, torque and accelerometer frames (groups 10-12) [§3.3], the hand
  pucks' tactile FULL frames (group 9), and the safety broadcast ``0x540`` [§3.3].

Property ids depend on the node's kind and firmware, so each node's messages use that node's
table (safety puck 10, F/T sensor 8, motor tables for pucks 1-7 and 11-14). Pucks in monitor
firmware (STAT 0) use other ids above 7; a DBC cannot follow that state. Frames are shorter
than the DBC length (a GET is 1 byte, a 16-bit reply 4): decode with cantools'
``allow_truncated=True``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Final

from wamcell.protocols.dbc import Message, Signal, write_dbc
from wamcell.protocols.puck.ids import GROUP_FLAG, HOST, Group, Node, bus_id
from wamcell.protocols.puck.properties import Kind, PropertyTable, property_table
from wamcell.protocols.puck.states import MotorMode, SafetyMode, Stat

SHIPPED: Final = Path(__file__).with_name("wam_puck.dbc")

#: node id -> DBC node name (reference §1.3)
NODES: Final = {
    HOST: "HOST", **{n: f"PUCK{n}" for n in range(1, 8)}, Node.FORCE_TORQUE: "FT", Node.SAFETY: "SAFETY",
    Node.HAND_F1: "HAND_F1", Node.HAND_F2: "HAND_F2", Node.HAND_F3: "HAND_F3",
    Node.HAND_SPREAD: "HAND_SPREAD",
}
MOTOR_NODES: Final = (1, 2, 3, 4, 5, 6, 7, 11, 12, 13, 14)
#: host groups and the nodes that listen (reference §1.4; libbarrett's memberships)
HOST_GROUPS: Final = {0: (1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13, 14), 1: (1, 2, 3, 4, 10), 2: (5, 6, 7, 10),
                      4: (1, 2, 3, 4, 5, 6, 7), 5: (11, 12, 13, 14)}
TORQUE_GROUPS: Final = (1, 2, 5)
TORQUE_HEADER: Final = 42 | 0x80
#: Motorola start bits (MSB) of the four 14-bit torque slots: bits 55..42, 41..28, 27..14, 13..0
TORQUE_STARTS: Final = (15, 17, 35, 53)


def tables(motor_vers: int = 175, safety_vers: int = 61) -> dict[int, PropertyTable]:
    """The property table of every node, for the given firmware."""
    motor = property_table(Kind.MOTOR, motor_vers)
    out = {n: motor for n in MOTOR_NODES}
    out[Node.SAFETY] = property_table(Kind.SAFETY, safety_vers)
    out[Node.FORCE_TORQUE] = property_table(Kind.FORCE_TORQUE)
    return out


def _choices(table: PropertyTable, name: str) -> dict[int, str]:
    if name == "STAT":
        return {int(s): s.name for s in Stat}
    if name == "MODE":
        enum = SafetyMode if table.kind is Kind.SAFETY else MotorMode
        return {int(m): m.name for m in enum}
    return {}


def _value(table: PropertyTable, name: str, width: int, mux: int, *, unit: str, comment: str) -> Signal:
    return Signal(name, 16, width, signed=True, mux=mux, unit=unit, choices=_choices(table, name),
                  comment=comment)


def _header(choices: dict[int, str], comment: str) -> Signal:
    return Signal("Header", 0, 8, mux="M", choices=choices, comment=comment)


def _request_signals(table: PropertyTable, torques: bool) -> tuple[Signal, ...]:
    """Byte-0 multiplexed GET/SET signals of a host frame. A SET value is as wide as the
    firmware variable, which keeps the low bits of libbarrett's 32-bit SETs (so DLC 4 and
    DLC 6 SETs of 16-bit properties both decode, as the puck reads them)."""
    heads: dict[int, str] = {}
    values: list[Signal] = []
    for p in table:
        heads[p.id] = f"GET_{p.name}"
        if torques and p.id | 0x80 == TORQUE_HEADER:
            continue
        heads[p.id | 0x80] = f"SET_{p.name}"
        values.append(_value(table, p.name, p.width, p.id | 0x80, unit=p.unit, comment=p.description))
    if torques:
        heads[TORQUE_HEADER] = "PACKED_TORQUES"
        values += [Signal(f"T{i + 1}", start, 14, little_endian=False, signed=True, mux=TORQUE_HEADER,
                          unit="puck torque unit", comment=f"torque for the puck with PIDX {i + 1}")
                   for i, start in enumerate(TORQUE_STARTS)]
    header = _header(heads, "property id (GET) or id | 0x80 (SET)")
    return (header, *values)


def _reply_signals(table: PropertyTable) -> tuple[Signal, ...]:
    readable = [p for p in table if p.readable]
    header = _header({p.id | 0x80: p.name for p in readable}, "property id | 0x80")
    values: list[Signal] = []
    for p in readable:
        if table.kind is Kind.SAFETY and p.name == "PEN":
            values += _pen_fields(p.id | 0x80)
        else:
            values.append(_value(table, p.name, p.width, p.id | 0x80, unit=p.unit, comment=p.description))
    return (header, *values)


def _pen_fields(mux: int) -> list[Signal]:
    """PEN (32-bit) as its bit fields (reference §4.6): strict DBC tools refuse overlapping
    signals, so the fields stand in for the whole value."""
    levels = {1: "SAFE", 2: "WARNING", 4: "FAULT"}
    fields = [Signal(f"PEN_{name}", 16 + 3 * i, 3, mux=mux, choices=levels, comment=f"{name} level")
              for i, name in enumerate(("velocity", "torque", "voltage", "heartbeat", "other"))]
    return [
        *fields,
        Signal("PEN_display", 32, 8, mux=mux, comment="7-segment pattern (0x3F '0', 0x79 'E', ...)"),
        Signal("PEN_idle_light", 40, 1, mux=mux),
        Signal("PEN_activate_light", 41, 1, mux=mux),
        Signal("PEN_button", 42, 2, mux=mux, choices={0: "ESTOP", 1: "ACTIVATE", 2: "IDLE", 3: "NONE"}),
        Signal("PEN_unused", 44, 4, mux=mux, comment="bits 28..31, not used"),
    ]


def _position(node: int, group: int, name: str) -> Message:
    what = "motor" if group == Group.MOTOR_POSITION else "joint (secondary)"
    signals = (
        Signal("Marker", 6, 2, comment="bits 7..6 of byte 0; we send 0b10 (reference §8 question 1)"),
        Signal("Position", 5, 22, little_endian=False, signed=True, unit="count", comment=f"{what} encoder"),
        Signal("Secondary", 29, 22, little_endian=False, signed=True, unit="count",
               comment="DLC-6 form only: the secondary (joint) encoder"),
    )
    return Message(bus_id(node, group, group=True), name, 6, NODES[node], signals,
                   f"packed 22-bit position reply to GET {'P' if group == Group.MOTOR_POSITION else 'JP'}")


def _ft(group: Group, name: str, scale: float, unit: str) -> Message:
    axes = "XYZ"
    signals = tuple(Signal(f"{name[0].upper()}{a}", 16 * i, 16, signed=True, factor=1 / scale, unit=unit)
                    for i, a in enumerate(axes))
    flags = Signal("Flags", 48, 8, comment="DLC 7 only: bit 7 re-tare needed, bit 6 bad")
    return Message(bus_id(Node.FORCE_TORQUE, group, group=True), f"FT_{name.upper()}", 7, "FT",
                   (*signals, flags), f"F/T {name}: three int16, raw/{scale:g} = {unit}")


def _tactile(node: int) -> Message:
    starts = (3, 23, 27, 47, 51)
    cells = tuple(Signal(f"Cell{'ABCDE'[i]}", s, 12, little_endian=False, factor=1 / 256, unit="N/cm2")
                  for i, s in enumerate(starts))
    seq = Signal("Seq", 7, 4, little_endian=False, comment="frame 0..4: cells 5*Seq .. 5*Seq+4")
    return Message(bus_id(node, Group.TACT_FULL, group=True), f"{NODES[node]}_TACTILE", 8, NODES[node],
                   (seq, *cells), "tactile FULL data")


def messages(motor_vers: int = 175, safety_vers: int = 61) -> list[Message]:
    """Every message of the WAM bus for the given firmware."""
    t = tables(motor_vers, safety_vers)
    out: list[Message] = []
    for node, table in sorted(t.items()):
        out.append(Message(node, f"HOST_TO_{NODES[node]}", 6, "HOST", _request_signals(table, False),
                           f"host -> {NODES[node]}: GET / SET ({table.label} table)"))
        out.append(Message(bus_id(node, Group.OTHER, group=True), f"{NODES[node]}_REPLY", 6, NODES[node],
                           _reply_signals(table), f"{NODES[node]} -> group 6: property reply"))
    motor = t[1]
    for group in sorted(HOST_GROUPS):
        out.append(Message(GROUP_FLAG | group, f"HOST_TO_G{group}", 8, "HOST",
                           _request_signals(motor, group in TORQUE_GROUPS),
                           f"host -> group {group}: GET / SET" + (", packed torques" if group in TORQUE_GROUPS
                                                                  else "")))
    for node in MOTOR_NODES:
        out.append(_position(node, Group.MOTOR_POSITION, f"{NODES[node]}_POSITION"))
    out += [_position(n, Group.SECONDARY_POSITION, f"{NODES[n]}_JOINT_POSITION") for n in range(1, 8)]
    out += [_ft(Group.FT_FORCE, "force", 256.0, "N"), _ft(Group.FT_TORQUE, "torque", 4096.0, "N*m"),
            _ft(Group.FT_ACCEL, "accel", 1024.0, "g")]
    out += [_tactile(n) for n in (11, 12, 13, 14)]
    mode = Signal("MODE", 16, 16, signed=True, mux=8 | 0x80, choices=_choices(motor, "MODE"))
    out.append(Message(bus_id(Node.SAFETY, 0, group=True), "SAFETY_BROADCAST", 6, "SAFETY",
                       (_header({8 | 0x80: "SET_MODE"}, "assumed SET MODE (reference §8 question 5)"), mode),
                       "safety puck -> group 0 on pendant transitions; libbarrett discards it"))
    return out


def generate_dbc(motor_vers: int = 175, safety_vers: int = 61) -> str:
    """The DBC text for the WAM puck bus (see the module docstring)."""
    comment = (f"Barrett WAM puck CAN bus, generated by wamcell.protocols.puck.dbc from the property tables "
               f"(motor VERS {motor_vers}, safety VERS {safety_vers}); decode with allow_truncated=True")
    return write_dbc(NODES.values(), messages(motor_vers, safety_vers), comment)


def check_shipped(path: Path = SHIPPED) -> bool:
    """True when ``path`` holds exactly :func:`generate_dbc`'s output."""
    try:
        return path.read_text(encoding="utf-8") == generate_dbc()
    except OSError:
        return False


def main(argv: Iterable[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m wamcell.protocols.puck.dbc",
                                description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help=f"exit 1 unless {SHIPPED.name} is up to date")
    g.add_argument("--write", action="store_true", help=f"regenerate {SHIPPED.name}")
    p.add_argument("--motor-vers", type=int, default=175)
    p.add_argument("--safety-vers", type=int, default=61)
    ns = p.parse_args(None if argv is None else list(argv))
    if ns.check:
        ok = check_shipped()
        print(f"{SHIPPED.name}: {'up to date' if ok else 'differs from the property tables; run --write'}")
        return 0 if ok else 1
    if ns.write:
        SHIPPED.write_text(generate_dbc(), encoding="utf-8")
        return 0
    sys.stdout.write(generate_dbc(ns.motor_vers, ns.safety_vers))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
