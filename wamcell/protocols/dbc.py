"""A small, pure DBC writer: message and signal descriptions as frozen values -> DBC text.

Only what the WAM export needs: standard 11-bit ids, little-endian (Intel) and big-endian
(Motorola) integer signals with factor/offset, one multiplexer signal per message (simple
multiplexing, ``M`` / ``mN``), value tables (``VAL_``) and comments (``CM_``). The output is
deterministic (same input, same bytes) so a shipped file can be checked against it.

Bit numbering follows DBC: for a little-endian signal ``start`` is the bit number of its
least significant bit (``byte * 8 + bit``, bit 0 = LSB of the byte); for a big-endian signal
``start`` is the bit number of its *most* significant bit in the same numbering.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

#: the DBC receiver name meaning "nobody in particular"
NO_NODE = "Vector__XXX"


@dataclass(frozen=True, slots=True)
class Signal:
    """One signal. ``mux`` is ``None`` (always present), ``"M"`` (the multiplexer) or the
    multiplexer value under which this signal is present."""

    name: str
    start: int
    length: int
    little_endian: bool = True
    signed: bool = False
    factor: float = 1.0
    offset: float = 0.0
    unit: str = ""
    mux: int | str | None = None
    choices: Mapping[int, str] = field(default_factory=dict)
    comment: str = ""
    receivers: tuple[str, ...] = ()

    def limits(self) -> tuple[float, float]:
        """Physical minimum and maximum of the raw range."""
        if self.signed:
            lo, hi = -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        else:
            lo, hi = 0, (1 << self.length) - 1
        return lo * self.factor + self.offset, hi * self.factor + self.offset


@dataclass(frozen=True, slots=True)
class Message:
    """One CAN id: its name, length (bytes), sender node, signals and comment."""

    can_id: int
    name: str
    length: int
    sender: str
    signals: tuple[Signal, ...]
    comment: str = ""


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _signal_line(sig: Signal) -> str:
    mux = "" if sig.mux is None else (" M" if sig.mux == "M" else f" m{sig.mux}")
    order = "1" if sig.little_endian else "0"
    sign = "-" if sig.signed else "+"
    lo, hi = sig.limits()
    receivers = ",".join(sig.receivers) or NO_NODE
    return (
        f" SG_ {sig.name}{mux} : {sig.start}|{sig.length}@{order}{sign}"
        f" ({_num(sig.factor)},{_num(sig.offset)}) [{_num(lo)}|{_num(hi)}] {_quote(sig.unit)} {receivers}"
    )


def write_dbc(nodes: Iterable[str], messages: Iterable[Message], comment: str = "") -> str:
    """The DBC text for ``messages`` (sorted by id) sent among ``nodes``."""
    msgs = sorted(messages, key=lambda m: m.can_id)
    out = ['VERSION ""', "", "", "NS_ :", "\tCM_", "\tVAL_", "", "BS_:", ""]
    out.append("BU_: " + " ".join(nodes))
    out.append("")
    for msg in msgs:
        out.append(f"BO_ {msg.can_id} {msg.name}: {msg.length} {msg.sender}")
        out.extend(_signal_line(sig) for sig in msg.signals)
        out.append("")
    if comment:
        out.append(f"CM_ {_quote(comment)};")
    for msg in msgs:
        if msg.comment:
            out.append(f"CM_ BO_ {msg.can_id} {_quote(msg.comment)};")
        out.extend(f"CM_ SG_ {msg.can_id} {s.name} {_quote(s.comment)};" for s in msg.signals if s.comment)
    for msg in msgs:
        for sig in msg.signals:
            if sig.choices:
                pairs = " ".join(f"{k} {_quote(v)}" for k, v in sorted(sig.choices.items()))
                out.append(f"VAL_ {msg.can_id} {sig.name} {pairs} ;")
    return "\n".join(out) + "\n"
