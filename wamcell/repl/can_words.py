"""Completion words for the CAN console's parameters (pure given the session's knowledge)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from wamcell.errors import ProtocolError
from wamcell.repl.can_nodes import ALIASES, GROUP_MEMBERS, parse_node, table_for
from wamcell.repl.puck_control import FAULT_KINDS

if TYPE_CHECKING:
    from wamcell.repl.can_session import CanSession

_GROUPS = tuple(f"g{g}" for g in sorted(GROUP_MEMBERS))
_STAT_MODE = ("READY", "RESET", "IDLE", "TORQUE", "PID", "VELOCITY", "TRAPEZOIDAL", "ESTOP", "ACTIVE")


def can_words(session: CanSession, kind: str, typed: Sequence[str]) -> Iterable[str]:
    """Words for a parameter of ``kind``; ``typed`` is the line so far, command first."""
    if kind == "node":
        nodes = sorted(session.present) if session.present is not None else list(range(1, 15))
        return [*map(str, nodes), *_GROUPS, *ALIASES]
    if kind == "prop" and len(typed) >= 2:
        return _props(session, typed[1])
    if kind == "value" and len(typed) >= 3:
        return _values(session, typed[1], typed[2])
    if kind == "fault":
        return FAULT_KINDS
    if kind == "sniffarg" and len(typed) >= 2:
        what = typed[1].lower()
        if what == "node":
            return can_words(session, "node", typed)
        if what == "group":
            return [str(g) for g in range(13)]
        if what == "prop":
            return [p.name for p in table_for(parse_node("1"), session.known, "STAT")]
    return []


def _props(session: CanSession, node_text: str) -> list[str]:
    try:
        target = parse_node(node_text)
        return [p.name for p in table_for(target, session.known, "STAT")]
    except ProtocolError:
        return []


def _values(session: CanSession, node_text: str, prop: str) -> list[str]:
    if prop.upper() in ("STAT", "MODE"):
        return list(_STAT_MODE)
    if prop.upper() in ("SAVE", "LOAD", "DEF"):
        return _props(session, node_text)
    return []
