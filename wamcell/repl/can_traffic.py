"""Live traffic on the CAN console: one line per frame, and the ``sniff`` filter command.

Pure functions: :func:`view_of` decodes a frame with the puck codec (naming properties in
the table of the node it concerns, so firmware-aware) into the :class:`FrameView` a
:class:`SniffFilter` judges and the text to print; :func:`update_filter` applies a ``sniff``
command's arguments to a filter.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

from wamcell.errors import ProtocolError
from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import Group, Kind, split_id
from wamcell.repl.can_nodes import ALIASES, NodeInfo, Target, table_for
from wamcell.repl.language import CommandError
from wamcell.repl.sniff import FrameView, SniffFilter


def view_of(frame: CanFrame, known: Mapping[int, NodeInfo]) -> tuple[FrameView, str]:
    """The filter's view of ``frame`` and its one-line description.

    A frame the codec cannot decode is still shown, as ``ID#DATA (undecodable: why)``.
    """
    addr = split_id(frame.can_id)
    dest, group = (None, addr.dest) if addr.group else (addr.dest, None)
    view = FrameView(addr.sender, dest, group, None)
    about = addr.sender or (0 if addr.group else addr.dest)
    info = known.get(about)
    vers = info.vers if info is not None and info.complete and info.table().kind is Kind.MOTOR else None
    try:
        msg = puck.decode(frame)
        text = puck.describe(frame, vers=vers)
    except ProtocolError as exc:
        return view, f"{frame}  (undecodable: {exc})"
    return replace(view, prop=prop_of(msg, about, known)), text


def prop_of(msg: puck.Message, about: int, known: Mapping[int, NodeInfo]) -> str | None:
    """The property a message carries (a packed position is P, packed torques T)."""
    if isinstance(msg, puck.PositionReply):
        return "P" if msg.group == Group.MOTOR_POSITION else "JP"
    if isinstance(msg, puck.TorqueCommand):
        return "T"
    if isinstance(msg, puck.FtFrame):
        return "A" if msg.channel is puck.FtChannel.ACCEL else "FT"
    if isinstance(msg, puck.TactileFrame):
        return "TACT"
    return table_for(Target(about, False), dict(known), "STAT").name_of(msg.prop_id)


def update_filter(f: SniffFilter, args: Sequence[str]) -> SniffFilter:
    """``sniff [on|off|clear]`` or ``sniff node|group|prop VALUE...`` applied to ``f``."""
    what, values = (args[0].lower(), list(args[1:])) if args else ("", [])
    if what in ("on", "off", "clear", "") and values:
        raise CommandError(f"sniff {what}: takes no values")
    if what == "on":
        return replace(f, on=True)
    if what == "off":
        return replace(f, on=False)
    if what == "clear":
        return SniffFilter(on=f.on)
    if what not in ("node", "group", "prop"):
        return f
    if not values:
        raise CommandError(f"sniff {what}: give at least one value")
    if what == "prop":
        return f.with_props(frozenset(v.upper() for v in values))
    numbers = frozenset(_filter_number(what, v) for v in values)
    return f.with_nodes(numbers) if what == "node" else f.with_groups(numbers)


def _filter_number(what: str, text: str) -> int:
    """A node (``3``, ``safety``) or group (``3``, ``g3``) number for a sniff filter."""
    word = text.strip().lower()
    if what == "node" and word in ALIASES:
        return ALIASES[word]
    try:
        number = int(word[1:] if what == "group" and word.startswith("g") else word, 0)
    except ValueError:
        raise CommandError(f"sniff {what}: {text!r} is not a {what} number") from None
    if not 0 <= number <= 31:
        raise CommandError(f"sniff {what}: {number} is outside 0..31")
    return number
