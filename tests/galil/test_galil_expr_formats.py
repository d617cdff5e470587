"""Expressions (left-to-right evaluation, functions, operands) and number formats."""

from __future__ import annotations

import math

import pytest

from wamcell.errors import ProtocolError
from wamcell.protocols.galil import (
    CommandError,
    NumberFormat,
    evaluate,
    format_number,
    format_numbers,
    parse_expr,
    parse_number,
)
from wamcell.protocols.galil.tables import format_tc1, parse_tc1, tc_text


class FakeEnv:
    def __init__(self) -> None:
        self.vars = {"x": 5.0}

    def variable(self, name: str) -> float:
        if name not in self.vars:
            raise CommandError(1, f"no variable {name}")
        return self.vars[name]

    def operand(self, name: str, axis: str | None) -> float:
        return {("TP", "A"): 314500.0, ("TC", None): 0.0, ("TIME", None): 42.0}[(name, axis)]

    def element(self, array: str, index: int) -> float:
        raise CommandError(82, f"no array {array}")

    def function(self, name: str, arg: float) -> float:
        if name == "AN":
            return 1.25
        raise CommandError(57, f"no function {name}")


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1+2*3", 9.0),  # left to right, no precedence (DMC-18x6 reference)
        ("1+(2*3)", 7.0),
        ("-2*3", -6.0),
        ("3*-2", -6.0),
        ("10/4", 2.5),
        ("$10", 16.0),
        ("$A.8", 10.5),
        ("6&3", 2.0),
        ("6|3", 7.0),
        ("x=5", 1.0),
        ("x<>5", 0.0),
        ("x>=5", 1.0),
        ("_TPA", 314500.0),
        ("_TPX+1", 314501.0),
        ("TIME", 42.0),
        ("@SIN[270]", -1.0),
        ("@ABS[-3]", 3.0),
        ("@INT[-2.5]", -3.0),
        ("@FRAC[2.25]", 0.25),
        ("@SQR[16]", 4.0),
        ("@AN[1]", 1.25),
        ("-(1+2)", -3.0),
        ("--4", 4.0),
    ],
)
def test_evaluate(text: str, value: float) -> None:
    assert math.isclose(evaluate(parse_expr(text), FakeEnv()), value, abs_tol=1e-12)


@pytest.mark.parametrize(
    ("text", "tc"), [("y", 1), ("a[1]", 82), ("@FOO[1]", 57), ("1/0", 6), ("@SQR[-1]", 6)]
)
def test_evaluation_errors(text: str, tc: int) -> None:
    with pytest.raises(CommandError) as info:
        evaluate(parse_expr(text), FakeEnv())
    assert info.value.tc == tc


@pytest.mark.parametrize(
    ("value", "fmt", "lz", "text"),
    [
        (21, NumberFormat(10, 0), False, " 21"),
        (21, NumberFormat(5, 2), False, " 21.00"),
        (21, NumberFormat(5, 2, True), False, "$00015.00"),  # PF -5.2 (ref §1.3)
        (3, NumberFormat(10, 4), False, " 3.0000"),
        (-1, NumberFormat(10, 4), False, " -1.0000"),
        (-10, NumberFormat(10, 0), False, " -10"),
        (1 / 3, NumberFormat(10, 4), False, " 0.3333"),
        (2.5, NumberFormat(10, 0), False, " 3"),  # halves away from zero
        (-2.5, NumberFormat(10, 0), False, " -3"),
        (-0.00001, NumberFormat(10, 4), False, " 0.0000"),  # no "-0"
        (1000, NumberFormat(2, 4), False, " 99.9999"),  # clamped (VF 2.4 example)
        (1, NumberFormat(3, 0), True, "001"),  # LZ0 (TB example)
        (0, NumberFormat(10, 0), True, "0000000000"),
        (float("inf"), NumberFormat(10, 0), False, " 2147483648"),
        (float("nan"), NumberFormat(10, 0), False, " 0"),
    ],
)
def test_format_number(value: float, fmt: NumberFormat, lz: bool, text: str) -> None:
    assert format_number(value, fmt, leading_zeros=lz) == text


def test_format_numbers_and_parse_back() -> None:
    text = format_numbers([200, -10, 0, -110], NumberFormat(10, 0))
    assert text == " 200, -10, 0, -110"
    assert [parse_number(p) for p in text.split(",")] == [200, -10, 0, -110]


def test_number_format_from_pf_argument() -> None:
    assert NumberFormat.from_value(10.4) == NumberFormat(10, 4)
    assert NumberFormat.from_value(10) == NumberFormat(10, 0)
    assert NumberFormat.from_value(-5.2) == NumberFormat(5, 2, True)
    assert NumberFormat(5, 2, True).as_value() == -5.2
    with pytest.raises(ProtocolError):
        NumberFormat(11, 0)


@pytest.mark.parametrize("bad", ["", "abc", "1 2", "--1", "$", "$" + "F" * 20, "1e5"])
def test_parse_number_rejects(bad: str) -> None:
    with pytest.raises(ProtocolError):
        parse_number(bad)


def test_tc_table_text() -> None:
    assert format_tc1(22) == "22 Begin not possible due to Limit Switch"
    assert tc_text(999) == "Error 999"
    with pytest.raises(ProtocolError):
        parse_tc1("Unrecognized")
