"""``wamcell can``: decode and encode WAM puck CAN frames by hand.

Usage::

    wamcell can decode ID#DATA [ID#DATA ...]     one line per frame, e.g. 0x423 puck1→grp3 position=0
    wamcell can decode -                          candump lines (log or screen format) from stdin
    wamcell can encode torques --group G T1 T2 T3 [T4] [--prop T]      e.g. 401#AA0004002000C004
    wamcell can encode position PUCK COUNTS [--secondary JP]           e.g. 423#800000
    wamcell can encode get NODE PROP [--vers N]                        NODE = 3 or g4
    wamcell can encode set NODE PROP VALUE [--vers N] [--dlc 4]        e.g. 003#850002000000
    wamcell can encode reply PUCK PROP VALUE [--vers N]                e.g. 426#85000200
    wamcell can encode ft force|torque|accel X Y Z [--flags B]         N, N·m, g
    wamcell can encode tactile PUCK SEQ C1 C2 C3 C4 C5                 raw 12-bit cells
    wamcell can encode joint-torques [--arm wam7w] J1 .. J7            N·m → frames for groups 1, 2

Property names resolve in the table of the addressed node (10 safety, 8 F/T, else motor;
``--vers`` picks the motor firmware, default >= 175). Bad input: exit code 2 and one line on
stderr saying what is wrong.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn, TextIO

from wamcell.errors import ProtocolError, WamcellError
from wamcell.links.candump import parse_candump
from wamcell.protocols import puck
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck.properties import Kind, PropertyTable, default_table_for_node
from wamcell.transmission import transmission


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _integer(text: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def _build_parser() -> _Parser:
    p = _Parser(prog="wamcell can", description="decode and encode WAM puck CAN frames")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    dec = sub.add_parser("decode", help="decode frames (ID#DATA ... or - for candump lines on stdin)")
    dec.add_argument("frames", nargs="+", metavar="ID#DATA")
    dec.add_argument("--vers", type=_integer, help="motor firmware VERS for property names")
    enc = sub.add_parser("encode", help="encode one frame in cansend form")
    what = enc.add_subparsers(dest="what", required=True, parser_class=_Parser)
    t = what.add_parser("torques", help="packed torques, puck units")
    t.add_argument("--group", type=_integer, required=True)
    t.add_argument("--prop", default="T", help="torque property (name or id; default T = 42)")
    t.add_argument("--vers", type=_integer)
    t.add_argument("torques", type=_number, nargs="+")
    pos = what.add_parser("position", help="packed position reply")
    pos.add_argument("puck", type=_integer)
    pos.add_argument("counts", type=_integer)
    pos.add_argument("--secondary", type=_integer, help="joint encoder counts (DLC 6 form)")
    for name in ("get", "set", "reply"):
        q = what.add_parser(name, help=f"property {name}")
        q.add_argument("node", help="node id, or gN for a group" if name != "reply" else "replying puck id")
        q.add_argument("prop", help="property name (or id)")
        if name != "get":
            q.add_argument("value", type=_integer)
        q.add_argument("--vers", type=_integer, help="motor firmware VERS (default >= 175)")
        if name == "set":
            q.add_argument("--dlc", type=_integer, choices=(4, 6), default=6)
    ft = what.add_parser("ft", help="F/T sensor frame")
    ft.add_argument("channel", choices=("force", "torque", "accel"))
    ft.add_argument("xyz", type=_number, nargs=3)
    ft.add_argument("--flags", type=_integer)
    jt = what.add_parser("joint-torques", help="both packed torque frames from 7 joint torques, N·m")
    jt.add_argument("--arm", default="wam7w", help="arm configuration (default wam7w)")
    jt.add_argument("torques", type=_number, nargs=7)
    tac = what.add_parser("tactile", help="tactile FULL frame")
    tac.add_argument("puck", type=_integer)
    tac.add_argument("seq", type=_integer)
    tac.add_argument("cells", type=_integer, nargs=5)
    return p


def _table(node: int, group: bool, vers: int | None) -> PropertyTable:
    table = default_table_for_node(0 if group else node)
    if vers is not None and table.kind is Kind.MOTOR:
        return puck.property_table(Kind.MOTOR, vers)
    return table


def _prop_id(table: PropertyTable, text: str) -> tuple[int, int]:
    """(id, width) of a property given by name or number."""
    try:
        pid = int(text, 0)
    except ValueError:
        p = table.prop(text)
        return p.id, p.width
    known = table.get(pid)
    if not 0 <= pid <= 127:
        raise ProtocolError(f"property id {pid} is not 0..127")
    return pid, known.width if known is not None else 16


def _encode(args: argparse.Namespace) -> tuple[CanFrame, ...]:
    w = args.what
    if w == "joint-torques":
        return puck.make_wam_torques(list(transmission(args.arm).puck_torques(args.torques)))
    return (_encode_one(args),)


def _encode_one(args: argparse.Namespace) -> CanFrame:
    w = args.what
    if w == "torques":
        pid, _ = _prop_id(_table(1, False, args.vers), args.prop)
        return puck.make_torques(args.group, args.torques, prop_id=pid)
    if w == "position":
        return puck.make_position_reply(args.puck, args.counts, args.secondary)
    if w == "ft":
        ch = puck.FtChannel[args.channel.upper()]
        return puck.make_ft_frame(ch, puck.ft_raw(ch, args.xyz), flags=args.flags)
    if w == "tactile":
        return puck.make_tactile_full(args.puck, args.seq, args.cells)
    if w == "reply":
        node = _integer_arg(args.node, "puck id")
        pid, width = _prop_id(_table(node, False, args.vers), args.prop)
        return puck.make_reply(node, pid, args.value, width=width)
    node, group = puck.parse_target(args.node)
    pid, _ = _prop_id(_table(node, group, args.vers), args.prop)
    if w == "get":
        return puck.make_get(node, pid, group=group)
    return puck.make_set(node, pid, args.value, group=group, dlc=args.dlc)


def _integer_arg(text: str, what: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise ProtocolError(f"{what} {text!r} is not an integer") from None


def _decode_all(items: Sequence[str], vers: int | None, stdin: TextIO, out: TextIO, err: TextIO) -> int:
    rc = 0
    lines: list[tuple[str, bool]] = []
    for item in items:
        if item == "-":
            lines.extend((line, True) for line in stdin if line.strip() and not line.lstrip().startswith("#"))
        else:
            lines.append((item, False))
    for text, is_log in lines:
        try:
            if is_log:
                frame, channel = parse_candump(text)
                stamped = text.lstrip().startswith("(")
                prefix = f"({frame.timestamp:.6f}) {channel} " if stamped else f"{channel} "
            else:
                frame, prefix = CanFrame.parse(text), ""
            print(prefix + puck.describe(frame, vers=vers), file=out)
        except WamcellError as e:
            print(f"wamcell can: {text.strip()}: {e}", file=err)
            rc = 2
    return rc


def main(argv: list[str] | None = None, *, stdin: TextIO | None = None, stdout: TextIO | None = None,
         stderr: TextIO | None = None) -> int:
    """Entry point of ``wamcell can``; returns 0, or 2 for bad input."""
    out, err = stdout or sys.stdout, stderr or sys.stderr
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help(file=out)
        return 0 if argv else 2
    try:
        args = parser.parse_args(argv)
        if args.cmd == "decode":
            return _decode_all(args.frames, args.vers, stdin or sys.stdin, out, err)
        for frame in _encode(args):
            print(frame, file=out)
        return 0
    except SystemExit as e:  # argparse's --help
        return e.code if isinstance(e.code, int) else 0
    except _UsageError as e:
        print(f"wamcell can: {e}", file=err)
        return 2
    except WamcellError as e:
        print(f"wamcell can: {e}", file=err)
        return 2
