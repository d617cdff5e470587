"""Command grammar: forms, errors with their TC, round trips (golden and property-based)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from wamcell.errors import ProtocolError
from wamcell.protocols.galil import (
    QUERY,
    Assign,
    Char,
    CommandError,
    Comment,
    Control,
    FieldCommand,
    MaskCommand,
    Message,
    MgFormat,
    Text,
    Value,
    encode_line,
    format_command,
    parse_command,
)
from wamcell.protocols.galil.commands import COMMANDS, Kind
from wamcell.protocols.galil.expr import BinOp, Num, Operand, Var


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("SP 5000", FieldCommand("SP", (Num(5000),))),
        ("SP5000", FieldCommand("SP", (Num(5000),))),
        ("PR ,2000", FieldCommand("PR", (None, Num(2000)))),
        ("SP 5000,6000", FieldCommand("SP", (Num(5000), Num(6000)))),
        ("PR ?,?,?,?", FieldCommand("PR", (QUERY,) * 4)),
        ("KP?", FieldCommand("KP", (QUERY,))),
        ("KDC= ?", FieldCommand("KD", (None, None, QUERY), explicit=True)),
        ("SPX=7", FieldCommand("SP", (Num(7),), explicit=True)),
        ("ACB=200000", FieldCommand("AC", (None, Num(200000)), explicit=True)),
        ("PA _TPA+100", FieldCommand("PA", (BinOp("+", Operand("TP", "A"), Num(100)),))),
        ("BG A", MaskCommand("BG", "A")),
        ("ST AB", MaskCommand("ST", "AB")),
        ("ST", MaskCommand("ST", "")),
        ("TP XY", MaskCommand("TP", "AB")),
        ("NO just a note", Comment("just a note", quote=False)),
        ("'note", Comment("note")),
        ("\x12\x16", Control("^R^V")),
        ("\x12\x13", Control("^R^S")),
        ("speed=25000", Assign("speed", Num(25000))),
        ('name="RAIL"', Assign("name", "RAIL")),
        ("v=_TPX", Assign("v", Operand("TP", "A"))),
        ('MG "a", x {F4.1}', Message((Text("a"), Value(Var("x"), MgFormat("F", 4, 1))))),
        ("MG {^7}", Message((Char(7),))),
        ("MG x{S4}{N}", Message((Value(Var("x"), MgFormat("S", 4)),), newline=False)),
        ("MG", Message(())),
        ("  TPA  ", MaskCommand("TP", "A")),
    ],
)
def test_forms(text: str, expected: object) -> None:
    assert parse_command(text) == expected


@pytest.mark.parametrize(
    ("text", "tc"),
    [
        ("bg", 1),
        ("XYZ", 1),
        ("_TPA", 1),  # operands are not commands (ref §1.1)
        ("x", 1),
        ("TP Q", 1),
        ("TP\x01", 1),
        ("SP 1+", 1),
        ("SP (1+2", 59),
        ("SP @FOO", 57),
        ("SP @ABS[1", 55),
        ('MG "open', 52),
        ('MG "why?"', 54),
        ("MG {Q}", 53),
        ("MG {F5.2}", 53),
        ("abcdefghi=1", 9),
        ('s="toolong7"', 52),
        ("SPA=", 50),
        ("SP 99999999999", 6),
        ("PA 1,2,3,4,5,6,7,8,9", 4),
        ("MG _TPAB", 4),
    ],
)
def test_errors_carry_the_tc(text: str, tc: int) -> None:
    with pytest.raises(CommandError) as info:
        parse_command(text)
    assert info.value.tc == tc
    assert isinstance(info.value, ProtocolError)


def test_values_refuse_impossible_construction() -> None:
    with pytest.raises(ProtocolError):
        FieldCommand("BG")
    with pytest.raises(ProtocolError):
        MaskCommand("SP")
    with pytest.raises(ProtocolError):
        MaskCommand("BG", "X")  # canonical letters only; the parser maps X to A
    with pytest.raises(ProtocolError):
        FieldCommand("SP", (Num(1), Num(2)), explicit=True)


def test_the_thesis_lines_build_as_values() -> None:
    cycle = [MaskCommand("TP", "A"), FieldCommand("PA", (Num(314500),))]
    assert encode_line(cycle) == b"TPA;PA 314500\r"
    assert encode_line(cycle, xyzw=True) == b"TPX;PA 314500\r"  # A.1.2 as the thesis writes it
    assert encode_line([FieldCommand("SP", (None, Num(5)), explicit=True)], xyzw=True) == b"SPY=5\r"
    init = [FieldCommand("SP", (Num(100000),)), FieldCommand("PT", (Num(1),)),
            FieldCommand("PA", (Num(314500),))]
    assert encode_line(init) == b"SP 100000;PT 1;PA 314500\r"  # A.3


# ---- property: parse(format(c)) == c over generated commands

_names = st.from_regex(r"[a-z][a-z0-9]{0,7}", fullmatch=True).filter(lambda s: s != "time")
_num = st.one_of(
    st.integers(-(2**31), 2**31 - 1).map(float),
    st.decimals(-1e6, 1e6, places=4).map(float),
).map(Num)
_operands = st.sampled_from(["TP", "SP", "BG", "TC"]).map(lambda n: Operand(n, "A"))
_atom = st.one_of(_num, _names.map(Var), _operands)
_ops = st.sampled_from(["+", "-", "*", "/", "&", "|", "<", ">", "=", "<=", ">=", "<>"])
_expr = st.recursive(
    _atom,
    lambda inner: st.builds(BinOp, _ops, inner, inner),
    max_leaves=6,
)
_field = st.one_of(st.none(), st.just(QUERY), _expr)
_axis_mn = st.sampled_from(sorted(m for m, s in COMMANDS.items() if s.kind is Kind.AXIS))
_mask_mn = st.sampled_from(sorted(m for m, s in COMMANDS.items() if s.kind is Kind.MASK))


def _strip(fields: list[object]) -> tuple[object, ...]:
    while fields and fields[-1] is None:
        fields.pop()
    return tuple(fields)


_commands = st.one_of(
    st.builds(lambda m, f: FieldCommand(m, _strip(f)), _axis_mn, st.lists(_field, max_size=4)),
    st.builds(lambda m, i, v: FieldCommand(m, (None,) * i + (v,), explicit=True), _axis_mn,
              st.integers(0, 7), st.one_of(st.just(QUERY), _expr)),
    st.builds(MaskCommand, _mask_mn, st.text("ABCDEFGH", max_size=3)),
    st.builds(Assign, _names, st.one_of(_expr, st.just(QUERY))),
    st.builds(lambda items, nl: Message(tuple(items), nl),
              st.lists(st.one_of(st.builds(Text, st.text("abc XYZ=:,;01", max_size=8)),
                                 st.builds(Value, _expr), st.builds(Char, st.integers(0, 255))), max_size=3),
              st.booleans()),
)


@given(_commands)
def test_round_trip(cmd: object) -> None:
    assert parse_command(format_command(cmd)) == cmd  # type: ignore[arg-type]
