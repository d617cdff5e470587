"""Rendering MG output and string values (pure: names get their values from an :class:`Env`).

``MG`` items are concatenated; numbers print in VF (with their leading sign space) unless an
item formatter says otherwise (ref §1.3-1.4: ``MG 1,2`` prints `` 1.0000 2.0000``):

* ``{Fm.n}`` -- m integer digits zero-padded and n decimals; ``{Zm.n}`` -- the same without
  leading zeros; ``{$m.n}`` -- hexadecimal; ``{Sn}`` -- the value's first n characters;
* ``{^n}`` -- the character n; ``{N}`` -- no CR LF at the end.

A string value (``x="RAIL"``) is its characters packed into the 48 bits of a Galil 32.16
number, first character most significant (6 characters at most).
"""

from __future__ import annotations

from wamcell.protocols.galil.expr import Env, evaluate
from wamcell.protocols.galil.formats import format_number
from wamcell.protocols.galil.grammar import MAX_STRING, Char, Message, MgFormat, Text
from wamcell.protocols.galil.tables import NumberFormat


def pack_string(text: str) -> float:
    """The number a variable holds after ``x="text"`` (at most 6 latin-1 characters)."""
    data = text.encode("latin-1")[:MAX_STRING].ljust(MAX_STRING, b"\0")
    return int.from_bytes(data, "big") / 65536


def unpack_string(value: float, length: int = MAX_STRING) -> str:
    """The characters of a string value, ``length`` of them, NULs dropped."""
    units: int = round(value * 65536) & ((1 << (8 * MAX_STRING)) - 1)
    data = units.to_bytes(MAX_STRING, "big")[: max(0, min(length, MAX_STRING))]
    text: str = data.replace(b"\0", b"").decode("latin-1")
    return text


def format_value(value: float, fmt: MgFormat | None, vf: NumberFormat, *, leading_zeros: bool = False) -> str:
    """One MG value in its item format, or VF."""
    if fmt is None:
        return format_number(value, vf, leading_zeros=leading_zeros)
    if fmt.kind == "S":
        return unpack_string(value, fmt.digits)
    number = NumberFormat(fmt.digits, fmt.decimals, hexadecimal=fmt.kind == "$")
    return format_number(value, number, leading_zeros=fmt.kind == "F")


def render_message(msg: Message, env: Env, vf: NumberFormat, *, leading_zeros: bool = False) -> str:
    """The text ``msg`` prints (without its CR LF); raises CommandError from evaluation."""
    parts: list[str] = []
    for item in msg.items:
        if isinstance(item, Text):
            parts.append(item.text)
        elif isinstance(item, Char):
            parts.append(chr(item.code))
        else:
            parts.append(format_value(evaluate(item.expr, env), item.fmt, vf, leading_zeros=leading_zeros))
    return "".join(parts)
