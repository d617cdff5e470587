"""The CAN console: property access by name, enumeration, wake, torques, raw frames, sniffing.

Every request is built with the puck codec (``wamcell.protocols.puck``) and its replies are
matched by id through :class:`~wamcell.repl.bus.BusMonitor`, then printed with their delay
after the request (ms). Replies go where the protocol puts them (reference §2.3, §3.1,
§3.3): ordinary properties on group 6, P on group 3, JP on group 7, the F/T sensor's FT and A
on groups 10-12. Frames no request waits for are the live traffic, printed when sniffing.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace

from wamcell.errors import LinkTimeout, ProtocolError
from wamcell.links.base import CanLink
from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import Group, Property, PropertyTable, split_id
from wamcell.protocols.puck.properties import ROLE, STAT, UNKNOWN, VERS, Kind
from wamcell.repl.bus import BusMonitor, Reply
from wamcell.repl.can_nodes import (
    GROUP_MEMBERS,
    NodeInfo,
    Target,
    members,
    node_name,
    parse_node,
    parse_value,
    table_for,
    value_text,
)
from wamcell.repl.can_traffic import update_filter, view_of
from wamcell.repl.can_words import can_words
from wamcell.repl.language import Command, CommandError, CommandTable, Param
from wamcell.repl.shell import Output
from wamcell.repl.sniff import SniffFilter

#: feedback groups a puck may answer on (reference §1.4)
FEEDBACK = frozenset({3, 6, 7, 10, 11, 12})
#: how long libbarrett's enumeration waits for each STAT probe, ms (reference §4.2)
LIBBARRETT_PROBE_MS = 1.0
#: F/T properties answered by sensor frames instead of a group-6 reply (reference §3.3)
FT_FRAMES = {"FT": (Group.FT_FORCE, Group.FT_TORQUE), "A": (Group.FT_ACCEL,)}


@dataclass(frozen=True, slots=True)
class CanOptions:
    """Timing of the console's requests, s. Defaults follow libbarrett (reference §7.1,
    §4.3): replies within 1 s, 10 ms between wake commands, 1 s for pucks to come up."""

    timeout: float = 1.0
    probe_window: float = 0.25
    wake_spacing: float = 0.01
    wake_settle: float = 1.0
    sniff: bool = False


@dataclass
class CanSession:
    """One console attached to one CAN link; see the module docstring."""

    link: CanLink
    out: Output
    options: CanOptions = field(default_factory=CanOptions)
    prompt: str = "can> "
    known: dict[int, NodeInfo] = field(default_factory=dict)
    present: set[int] | None = None
    sniffing: SniffFilter = field(default_factory=SniffFilter)

    def __post_init__(self) -> None:
        self.monitor = BusMonitor(self.link, self._on_frame)
        self.table = CommandTable()
        self.sniffing = replace(self.sniffing, on=self.options.sniff)
        for command in self._commands():
            self.table.add(command)

    def start(self) -> None:
        self.monitor.start()

    async def aclose(self) -> None:
        await self.monitor.aclose()
        await self.link.aclose()

    def forget(self) -> None:
        """Drop what was read from the nodes (after an E-stop their firmware changes)."""
        self.known.clear()

    def words(self, kind: str, typed: Sequence[str]) -> Iterable[str]:
        return can_words(self, kind, typed)

    def _commands(self) -> list[Command]:
        node, prop = Param("NODE", "node"), Param("PROP", "prop")
        return [
            Command("enumerate", (), "find the nodes (GET STAT to 1..31), read ROLE and VERS",
                    self._enumerate),
            Command("wake", (Param("NODE", "node", optional=True, repeat=True),),
                    "SET STAT=2 on monitor pucks (default: all found asleep), check READY", self._wake),
            Command("get", (node, prop), "GET a property by name (NODE: 3, g4, safety, ft)", self._get),
            Command("set", (node, prop, Param("VALUE", "value")),
                    "SET a property by name; VALUE a number or a name (READY, TORQUE, VL1...)", self._set),
            Command("torques", (Param("T", "torque", repeat=True),),
                    "packed torques in puck units: 7 values (groups 1 and 2) or gN and up to 4",
                    self._torques),
            Command("raw", (Param("ID#DATA", "frame", repeat=True),),
                    "send frames as given; a GET waits for its replies", self._raw),
            Command("sniff", (Param("WHAT", "choice", optional=True,
                                    choices=("on", "off", "clear", "node", "group", "prop")),
                              Param("VALUE", "sniffarg", optional=True, repeat=True)),
                    "live decoded traffic: on/off/clear, or filter by node, group, prop", self._sniff),
            Command("nodes", (), "what the console knows about each node", self._nodes),
            Command("timeout", (Param("MS", optional=True),), "show or set the reply timeout", self._timeout),
        ]

    # --- live traffic ----------------------------------------------------------------------

    def _on_frame(self, frame: CanFrame, now: float) -> None:
        if not self.sniffing.on:
            return
        view, text = view_of(frame, self.known)
        if self.sniffing.matches(view):
            self.out.line(f"{(now - self.monitor.t0) * 1000:11.3f} ms  {text}")

    # --- requests --------------------------------------------------------------------------

    async def _ask(
        self, target: Target, prop: Property, table: PropertyTable
    ) -> tuple[list[Reply], list[int]]:
        """GET ``prop`` from ``target``; the replies and the nodes that stayed silent."""
        expected = members(target, self._reachable())
        ids = self._reply_ids(prop, table, expected)

        def match(f: CanFrame) -> bool:
            if f.can_id not in ids:
                return False
            return f.can_id & 0x1F != Group.OTHER or (len(f.data) > 0 and f.data[0] == prop.id | 0x80)

        frames = [puck.make_get(target.number, prop.id, group=target.group)]
        replies = await self.monitor.request(frames, match, len(ids), self.options.timeout)
        heard = {split_id(r.frame.can_id).sender for r in replies}
        return replies, [n for n in expected if n not in heard]

    def _reachable(self) -> Iterable[int]:
        """Nodes a group request may reach: those enumerated, else every usual node."""
        return self.present if self.present is not None else (*GROUP_MEMBERS[0], 10)

    def _reply_ids(self, prop: Property, table: PropertyTable, nodes: Sequence[int]) -> set[int]:
        """Ids the replies come on: F/T sensor frames, packed positions, or group 6."""
        if table.kind is Kind.FORCE_TORQUE and prop.name in FT_FRAMES:
            return {puck.from_puck(8, g) for g in FT_FRAMES[prop.name]}
        group = Group.OTHER
        if table.kind is Kind.MOTOR:
            group = {"P": Group.MOTOR_POSITION, "JP": Group.SECONDARY_POSITION}.get(prop.name, Group.OTHER)
        return {puck.from_puck(n, group) for n in nodes}

    async def _read(self, node: int, prop_id: int) -> int:
        """One fixed-id property (ROLE, STAT, VERS) of ``node``."""
        frame = puck.make_get(node, prop_id)
        replies = await self.monitor.request([frame], reply_to(node, prop_id), 1, self.options.timeout)
        if not replies:
            raise LinkTimeout(f"{node_name(node)} did not answer GET {UNKNOWN.name_of(prop_id)} within "
                              f"{self.options.timeout * 1000:.0f} ms")
        return puck.parse_reply(replies[0].frame).value

    async def _read_info(self, node: int, stat: int | None = None) -> NodeInfo:
        """ROLE, STAT and VERS of ``node`` (fixed ids), cached."""
        role = await self._read(node, ROLE)
        stat = await self._read(node, STAT) if stat is None else stat
        info = NodeInfo(role, stat, await self._read(node, VERS))
        self.known[node] = info
        return info

    async def _resolve(self, target: Target, name: str) -> tuple[PropertyTable, Property]:
        """The table and property ``name`` for ``target``.

        For a node, STAT is read first on every request (a puck may have dropped to monitor
        firmware after an E-stop since we last looked); when it changed, or the node is new,
        ROLE and VERS are read again and the table they select is announced.
        """
        if not target.group and name.upper() not in ("VERS", "ROLE", "STAT"):
            node = target.number
            stat = await self._read(node, STAT)
            cached = self.known.get(node)
            if cached is None or not cached.complete or cached.stat != stat:
                info = await self._read_info(node, stat)
                t = info.table()
                self.out.line(f"({node_name(node)}: {t.label}; ROLE {value_text(t, 'ROLE', info.role or 0)}, "
                              f"STAT {value_text(t, 'STAT', stat)}, VERS {info.vers})")
        table = table_for(target, self.known, name)
        return table, table.prop(name)

    # --- commands --------------------------------------------------------------------------

    async def _get(self, args: list[str]) -> None:
        target = parse_node(args[0])
        table, prop = await self._resolve(target, args[1])
        if not prop.readable:
            raise CommandError(f"get: {prop.name} is write-only in the {table.label} table (a command)")
        replies, silent = await self._ask(target, prop, table)
        for reply in replies:
            self.out.line(self._reply_text(reply, prop, table))
        if silent and (not target.group or not replies):
            who = ", ".join(node_name(n) for n in silent)
            raise LinkTimeout(f"no reply from {who} within {self.options.timeout * 1000:.0f} ms")
        if silent:
            self.out.line(f"(silent: {', '.join(node_name(n) for n in silent)})")

    def _reply_text(self, reply: Reply, prop: Property, table: PropertyTable) -> str:
        msg = puck.decode(reply.frame)
        sender = split_id(reply.frame.can_id).sender
        if isinstance(msg, puck.PropertyReply):
            node_table = table_for(Target(sender, False), self.known, prop.name)
            body = f"{prop.name} = {value_text(node_table, prop.name, msg.value)}"
        elif isinstance(msg, puck.PositionReply):
            sec = f", secondary {msg.secondary}" if msg.secondary is not None else ""
            body = f"{prop.name} = {msg.position}{sec} (packed, group {msg.group})"
        elif isinstance(msg, puck.FtFrame):
            unit = {"FORCE": "N", "TORQUE": "N·m", "ACCEL": "g"}[msg.channel.name]
            body = f"{msg.channel.name.lower()} = ({', '.join(f'{v:g}' for v in msg.values)}) {unit}"
        else:
            body = puck.describe(reply.frame)
        return f"{node_name(sender):<8}{body:<48} {reply.ms:8.2f} ms"

    async def _set(self, args: list[str]) -> None:
        target = parse_node(args[0])
        table, prop = await self._resolve(target, args[1])
        if not prop.writable:
            raise CommandError(f"set: {prop.name} is read-only in the {table.label} table "
                               "(use raw to send it anyway)")
        value = parse_value(table, prop.name, args[2])
        frame = puck.make_set(target.number, prop.id, value, group=target.group)
        await self.monitor.send([frame])
        if prop.name == "STAT":
            for n in members(target, self.known):
                self.known.pop(n, None)
        self.out.line(f"sent {frame}  SET {prop.name} = {value_text(table, prop.name, value)} → {target}")

    async def _torques(self, args: list[str]) -> None:
        group: int | None = None
        values = args
        if args[0].lower().startswith("g"):
            target = parse_node(args[0])
            group, values = target.number, args[1:]
        try:
            torques = [float(v) for v in values]
        except ValueError:
            raise CommandError(f"torques: {' '.join(values)!r} are not all numbers (puck units)") from None
        if group is None:
            if len(torques) != 7:
                raise CommandError(f"torques: give 7 values (pucks 1-7), or gN and up to 4; "
                                   f"got {len(torques)}")
            frames: Sequence[CanFrame] = puck.make_wam_torques(torques)
        else:
            frames = [puck.make_torques(group, torques)]
        await self.monitor.send(frames)
        for frame in frames:
            self.out.line(f"sent {frame}  {puck.describe(frame)}")

    async def _raw(self, args: list[str]) -> None:
        frames = [CanFrame.parse(a) for a in args]
        gets = [f for f in frames if not f.can_id & 0x3E0 and len(f.data) == 1 and not f.data[0] & 0x80]
        # (sender, byte 0) of the group-6 replies asked for; other feedback groups by sender
        heads: set[tuple[int, int]] = set()
        for f in gets:
            a = split_id(f.can_id)
            heads.update((n, f.data[0] | 0x80) for n in members(Target(a.dest, a.group), self._reachable()))
        senders = {n for n, _ in heads}

        def match(f: CanFrame) -> bool:
            a = split_id(f.can_id)
            if not a.group or a.dest not in FEEDBACK or a.sender not in senders:
                return False
            return a.dest != Group.OTHER or (a.sender, f.data[0] if f.data else -1) in heads

        replies = await self.monitor.request(frames, match, len(heads), self.options.timeout)
        for frame in frames:
            self.out.line(f"sent {frame}  {view_of(frame, self.known)[1]}")
        for reply in replies:
            self.out.line(f"{view_of(reply.frame, self.known)[1]:<56} {reply.ms:8.2f} ms")
        if gets and not replies:
            self.out.line(f"(no reply within {self.options.timeout * 1000:.0f} ms)")

    async def _enumerate(self, args: list[str]) -> None:
        """GET STAT to every id 1..31 at once, then ROLE and VERS of whoever answered.

        libbarrett gives each probe 1 ms (reference §4.2); over socketcand and on a loaded
        host a reply takes longer, so the console listens for ``probe_window`` and shows
        each reply's delay, starring those libbarrett's 1 ms window would have missed.
        """
        start = time.perf_counter()
        probes = [puck.make_get(n, STAT) for n in range(1, 32)]
        stat_ids = {puck.from_puck(n, Group.OTHER) for n in range(1, 32)}
        replies = await self.monitor.request(
            probes, lambda f: f.can_id in stat_ids and f.data[:1] == b"\x85", None, self.options.probe_window)
        first: dict[int, Reply] = {}
        for r in replies:
            first.setdefault(split_id(r.frame.can_id).sender, r)
        found = sorted(first)
        self.known.clear()
        self.present = set(found)
        for node in found:
            await self._read_info(node, puck.parse_reply(first[node].frame).value)
        self.out.line(f"{'node':<8}{'ROLE':<27}{'STAT':<11}{'VERS':>5}  {'table':<18}STAT reply")
        for node in found:
            info, ms = self.known[node], first[node].ms
            t = info.table()
            late = " *" if ms > LIBBARRETT_PROBE_MS else ""
            self.out.line(f"{node_name(node):<8}{value_text(t, 'ROLE', info.role or 0):<27}"
                          f"{value_text(t, 'STAT', info.stat or 0):<11}{info.vers:>5}  {t.label:<18}"
                          f"{ms:7.2f} ms{late}")
        late_note = " (* later than libbarrett's 1 ms probe window)" if any(
            r.ms > LIBBARRETT_PROBE_MS for r in first.values()) else ""
        self.out.line(f"{len(found)} node(s) in {(time.perf_counter() - start) * 1000:.1f} ms{late_note}")

    async def _wake(self, args: list[str]) -> None:
        if args:
            nodes = [parse_node(a) for a in args]
            if any(t.group for t in nodes):
                raise CommandError("wake: name pucks, not groups (libbarrett wakes them one by one)")
            targets = [t.number for t in nodes]
        else:
            if self.present is None:
                await self._enumerate([])
            targets = [n for n, i in sorted(self.known.items()) if i.stat == puck.Stat.RESET]
            if not targets:
                self.out.line("no puck is in monitor (STAT 0); nothing to wake")
                return
        for node in targets:
            await self.monitor.send([puck.make_set(node, STAT, puck.Stat.READY)])
            await asyncio.sleep(self.options.wake_spacing)
        await asyncio.sleep(self.options.wake_settle)
        failed = []
        for node in targets:
            self.known.pop(node, None)
            info = await self._read_info(node)
            ok = info.stat == puck.Stat.READY
            failed += [] if ok else [node]
            self.out.line(f"{node_name(node):<8}{value_text(info.table(), 'STAT', info.stat or 0):<11}"
                          f"VERS {info.vers}  {info.table().label}")
        if failed:
            raise ProtocolError(f"wake: {', '.join(node_name(n) for n in failed)} did not become READY")

    async def _sniff(self, args: list[str]) -> None:
        self.sniffing = update_filter(self.sniffing, args)
        self.out.line(self.sniffing.describe())

    async def _nodes(self, args: list[str]) -> None:
        if not self.known:
            self.out.line("no node known yet (try 'enumerate')")
        for node, info in sorted(self.known.items()):
            label = info.table().label if info.complete else "incomplete"
            self.out.line(f"{node_name(node):<8}ROLE {info.role} STAT {info.stat} VERS {info.vers}  {label}")

    async def _timeout(self, args: list[str]) -> None:
        if args:
            try:
                ms = float(args[0])
            except ValueError:
                raise CommandError(f"timeout: {args[0]!r} is not a number of milliseconds") from None
            if not 0 < ms <= 60_000:
                raise CommandError(f"timeout: {ms:g} ms is outside (0, 60000]")
            self.options = replace(self.options, timeout=ms / 1000)
        self.out.line(f"reply timeout {self.options.timeout * 1000:g} ms")


def reply_to(node: int, prop_id: int) -> Callable[[CanFrame], bool]:
    """Matches ``node``'s group-6 reply carrying ``prop_id`` (byte 0 = id | 0x80)."""
    can_id, head = puck.from_puck(node, Group.OTHER), prop_id | 0x80

    def match(frame: CanFrame) -> bool:
        return frame.can_id == can_id and frame.data[:1] == bytes((head,))

    return match
