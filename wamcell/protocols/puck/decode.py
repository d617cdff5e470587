"""Classify any puck-bus frame into its message value, and describe it in one line.

:func:`parse_host_frame` is the device side's entry point (what did the host ask?);
:func:`decode` handles both directions (used by the CLI, the REPL and logs). Everything
malformed raises :class:`ProtocolError` saying what is wrong, and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable

from wamcell.errors import ProtocolError
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck.ids import FROM_MASK, GROUP_FLAG, HOST, Address, Node, split_id
from wamcell.protocols.puck.messages import (
    GetRequest,
    PropertyReply,
    SetRequest,
    parse_get,
    parse_reply,
    parse_set,
)
from wamcell.protocols.puck.packed import PositionReply, TorqueCommand, parse_position, parse_torques
from wamcell.protocols.puck.pendant import decode_pen
from wamcell.protocols.puck.properties import (
    Kind,
    PropertyTable,
    default_table_for_node,
    property_table,
)
from wamcell.protocols.puck.sensors import FtFrame, TactileFrame, parse_ft, parse_tactile_full

Message = GetRequest | SetRequest | PropertyReply | PositionReply | TorqueCommand | FtFrame | TactileFrame
HostRequest = GetRequest | SetRequest | TorqueCommand

#: SETs whose value is itself a property id
_ID_VALUED = frozenset({"SAVE", "LOAD", "DEF"})


def parse_host_frame(frame: CanFrame) -> HostRequest:
    """Device side: decode a frame sent by the host (FROM = 0).

    DLC 1 → GET; DLC 4/6 → SET; DLC 8 to a group → packed torques.
    """
    can_id, n = frame.can_id, len(frame.data)
    if can_id & FROM_MASK:
        raise ProtocolError(f"0x{can_id:03X} was not sent by the host (FROM = {(can_id & FROM_MASK) >> 5})")
    if n == 1:
        return parse_get(frame)
    if n in (4, 6):
        return parse_set(frame)
    if n == 8 and can_id & GROUP_FLAG:
        return parse_torques(frame)
    raise ProtocolError(
        f"host frame 0x{can_id:03X} has DLC {n}: GET is 1, SET 4 or 6, packed torques 8 (to a group)"
    )


_PUCK_PARSERS: dict[int, Callable[[CanFrame], Message]] = {
    3: parse_position, 7: parse_position, 6: parse_reply,
    9: parse_tactile_full, 10: parse_ft, 11: parse_ft, 12: parse_ft,
}


def decode(frame: CanFrame) -> Message:
    """Decode a frame in either direction into its message value."""
    addr = split_id(frame.can_id)
    if addr.sender == HOST:
        return parse_host_frame(frame)
    if not addr.group:
        raise ProtocolError(f"0x{frame.can_id:03X}: pucks never send directed (non-group) frames")
    parser = _PUCK_PARSERS.get(addr.dest)
    if parser is not None:
        return parser(frame)
    if len(frame.data) in (4, 6):
        # a puck's SET to a group: the safety board broadcast 0x540 (reference §3.3)
        return parse_set(frame)
    raise ProtocolError(
        f"0x{frame.can_id:03X}: no known message from puck{addr.sender} to group {addr.dest} "
        f"with DLC {len(frame.data)}"
    )


def _table(node: int, vers: int | None) -> PropertyTable:
    table = default_table_for_node(node)
    if vers is not None and table.kind is Kind.MOTOR:
        return property_table(Kind.MOTOR, vers)
    return table


def _value_text(table: PropertyTable, prop_id: int, value: int) -> str:
    name = table.name_of(prop_id)
    if name == "PEN" and table.kind is Kind.SAFETY:
        try:
            return f"PEN=0x{value & 0xFFFFFFFF:08X} ({decode_pen(value)})"
        except ProtocolError as e:
            return f"PEN=0x{value & 0xFFFFFFFF:08X} (invalid: {e})"
    if name in _ID_VALUED and 0 <= value <= 0x7F:
        return f"{name}={value} ({table.name_of(value)})"
    return f"{name}={value}"


def describe(frame: CanFrame, *, vers: int | None = None) -> str:
    """One line for a frame, e.g. ``0x423 puck1→grp3 position=0``.

    ``vers`` selects the motor property table used to name ids (default: VERS >= 175).
    Raises :class:`ProtocolError` for a malformed frame.
    """
    msg = decode(frame)
    addr = split_id(frame.can_id)
    head = f"0x{frame.can_id:03X} {addr}"
    return f"{head} {_body(msg, addr, vers)}"


def _body(msg: Message, addr: Address, vers: int | None) -> str:
    if isinstance(msg, GetRequest):
        node = Node.HOST if msg.group else msg.dest
        return f"GET {_table(node, vers).name_of(msg.prop_id)}"
    if isinstance(msg, SetRequest):
        table = _table(msg.sender if msg.sender else (0 if msg.group else msg.dest), vers)
        width = " (16-bit)" if msg.dlc == 4 else ""
        return f"SET {_value_text(table, msg.prop_id, msg.value)}{width}"
    if isinstance(msg, PropertyReply):
        return _value_text(_table(msg.sender, vers), msg.prop_id, msg.value)
    if isinstance(msg, PositionReply):
        key = "position" if msg.group == 3 else "secondary_position"
        sec = f" secondary={msg.secondary}" if msg.secondary is not None else ""
        return f"{key}={msg.position}{sec}"
    if isinstance(msg, TorqueCommand):
        prop = "" if msg.prop_id == 42 else f" (prop {msg.prop_id})"
        return f"torques={','.join(str(s) for s in msg.slots)}{prop}"
    if isinstance(msg, FtFrame):
        unit = {10: "N", 11: "N·m", 12: "g"}[int(msg.channel)]
        vals = ", ".join(f"{v:g}" for v in msg.values)
        flags = f" flags=0x{msg.flags:02X}" if msg.flags is not None else ""
        return f"{msg.channel.name.lower()}=({vals}) {unit}{flags}"
    cells = ",".join(f"{p:g}" for p in msg.pressures)
    return f"tactile seq={msg.seq} cells[{5 * msg.seq}..]={cells} N/cm²"
