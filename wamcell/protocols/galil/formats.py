"""Number formatting of replies (device side) and number parsing of replies (host side).

Galil prints numbers by a format ``m.n`` (ref §1.3): position-type replies by PF (default
10.0, integers), variables and ``MG`` by VF (default 10.4, four decimals), others by fixed
formats (see :mod:`.tables`). Choices for the open points (ref §8 Q1):

* with LZ 1 (leading zeros removed, the default) a number is preceded by one space, and a
  negative number by a space and ``-`` (`` -10``, `` -1.0000``, `` -0.0363``): the DMC-41x3
  reference, which lists DMC1806, prints TPB/TEB/@INT and ``MG @SIN[270]`` so. Against it,
  a sign slot (``-0.0363``): the same reference's SH example ``-12435``, the DMC-40x0 OF
  example ``:-3.0000`` and the DMC-13x8 manual's LZ1 printout ``-9, 5, 0, 7``; no DMC-1816
  capture settles it (ref §8 Q1) and :func:`parse_number` reads both;
* with LZ 0 the integer part is zero-padded to ``m`` digits and no space is added
  (``0000000000``, the DMC-1700/1800 manual's printout);
* values beyond the format are clamped to the largest printable number (ref §1.3);
* halves round away from zero.
"""

from __future__ import annotations

import math
import re

from wamcell.errors import ProtocolError
from wamcell.protocols.galil.tables import NumberFormat


def format_number(value: float, fmt: NumberFormat, *, leading_zeros: bool = False) -> str:
    """``value`` as the controller prints it in format ``fmt`` (LZ 0 when ``leading_zeros``).

    >>> format_number(314500, NumberFormat(10, 0))
    ' 314500'
    >>> format_number(314500, NumberFormat(10, 4))
    ' 314500.0000'
    """
    if not math.isfinite(value):
        value = math.copysign(float(2**31), value) if not math.isnan(value) else 0.0
    base = 16 if fmt.hexadecimal else 10
    scale = base**fmt.decimals
    limit = base**fmt.digits * scale - 1  # largest printable magnitude, in units of 1/scale
    units = min(math.floor(abs(value) * scale + 0.5), limit)
    whole, frac = divmod(units, scale)
    negative = value < 0 and units != 0
    if fmt.hexadecimal:
        int_text = f"{whole:0{fmt.digits}X}" if fmt.digits else ""
        frac_text = f"{frac:0{fmt.decimals}X}" if fmt.decimals else ""
        body = "$" + int_text + ("." + frac_text if fmt.decimals else "")
        return ("-" if negative else "") + body
    int_text = f"{whole:0{fmt.digits}d}" if leading_zeros else str(whole)
    body = int_text + (f".{frac:0{fmt.decimals}d}" if fmt.decimals else "")
    sign = "-" if negative else ""
    return sign + body if leading_zeros else " " + sign + body


def format_numbers(values: list[float], fmt: NumberFormat, *, leading_zeros: bool = False) -> str:
    """Several axis values, comma-separated in axis order (ref §1.4: `` 200, -10, 0``)."""
    return ",".join(format_number(v, fmt, leading_zeros=leading_zeros) for v in values)


_NUMBER = re.compile(
    r"\s*([-+]?)\s*(?:(\d+\.?\d*|\.\d+)|\$([0-9A-Fa-f]+)(?:\.([0-9A-Fa-f]*))?)\s*\Z",
    re.ASCII,
)


def parse_number(text: str) -> float:
    """One number of a reply: decimal (`` -10``, ``0.3333``) or hex (``$00015.00``).

    Raises ``ProtocolError`` for anything else (empty text, letters, two numbers).
    """
    m = _NUMBER.match(text)
    if m is None:
        raise ProtocolError(f"{text!r} is not a Galil number")
    sign, dec, hex_int, hex_frac = m.groups()
    if dec is not None:
        value = float(dec)
    else:
        if len(hex_int) > 16:
            raise ProtocolError(f"{text!r}: hex number too long")
        value = float(int(hex_int, 16))
        if hex_frac:
            value += int(hex_frac[:8], 16) / 16 ** len(hex_frac[:8])
    return -value if sign == "-" else value


def parse_numbers(text: str) -> tuple[float, ...]:
    """All numbers of a reply: axis values separated by commas (``200,1000``, `` 0, -10``)
    or ``MG`` values separated by spaces (`` 10 15``). Raises ``ProtocolError``."""
    stripped = text.strip()
    if not stripped:
        raise ProtocolError("empty reply where numbers were expected")
    parts = stripped.split(",") if "," in stripped else _MG_SPLIT.split(stripped)
    return tuple([parse_number(p) for p in parts])


#: where ``MG`` values separated by spaces split (compiled once: a reply is parsed per cycle)
_MG_SPLIT = re.compile(r"\s+(?=[-+$\d.])", re.ASCII)
