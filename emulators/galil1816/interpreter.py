"""The DMC command interpreter: one parsed command -> its effect and its reply (synchronous).

It is the device role of the shared codec (STYLE 4): every refusal becomes ``?`` plus a TC
code kept for ``TC``; nothing a host sends can raise out of :meth:`Interpreter.run`.
Commands that hold their ``:`` (WT, AM, MC, BN) return a :class:`Wait` that the device awaits
on its clock before answering. The DMC-1816 has one axis, A (X); a field or mask naming
another axis is refused with TC 4 "Operand error" (ref §8 Q2 leaves the 18x6's choice open).
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

from emulators.galil1816.axis import Axis
from wamcell.protocols.galil import (
    COMMANDS,
    ERROR,
    OK,
    PF_DEFAULT,
    QUERY,
    VF_DEFAULT,
    Assign,
    CommandError,
    Control,
    Data,
    Download,
    ErrorCode,
    Expr,
    FieldCommand,
    Kind,
    MaskCommand,
    Message,
    NumberFormat,
    Program,
    Query,
    Reply,
    coerce,
    evaluate,
    format_number,
    format_tc1,
    parse_command,
)
from wamcell.protocols.galil.commands import FieldSpec, ReplyFormat
from wamcell.protocols.galil.expr import Num, fixed
from wamcell.protocols.galil.message import pack_string, render_message
from wamcell.protocols.galil.tables import INTEGER

log = logging.getLogger(__name__)

MAX_VARIABLES: Final = 510
#: TI's format (DMC-1400 reference TI: default format 3.0).
TI_FORMAT: Final = NumberFormat(3, 0)
#: The DMC-1816's digital inputs IN1..IN8.
INPUTS: Final = 8
#: TC for a program command on a controller without a program: XQ finds no label (TC 10
#: "Empty program line or undefined label"); DL of a non-empty program finds no room (TC 60
#: "Download error - line too long or too many lines").
NO_LABEL: Final = 10
NO_PROGRAM_SPACE: Final = 60
#: Operands that read an axis the way its interrogation command does.
_READINGS: Final = ("TP", "TD", "TE", "RP", "TV", "TT", "SC", "TS")


@dataclass(frozen=True, slots=True)
class Wait:
    """Hold the ``:``: ``ms`` milliseconds (WT, BN), or until the profile completes (AM), or
    until it completes and the encoder has reached the target (MC, with TW as timeout)."""

    kind: str  # "ms" | "motion" | "in_position"
    ms: float = 0.0


@dataclass
class Globals:
    """Controller-wide state (not per axis)."""

    tc: int = 0
    variables: dict[str, float] = field(default_factory=dict)
    pf: NumberFormat = PF_DEFAULT
    vf: NumberFormat = VF_DEFAULT
    lz: float = 1
    eo: float = 1
    cw: list[float] = field(default_factory=lambda: [2.0, 0.0])
    tm: float = 1000.0
    inputs: int = 0xFF  # IN1..IN8, bit n-1 = input n; unconnected inputs read high


@dataclass
class Identity:
    revision: str = "DMC1816 Rev 1.1a"
    serial: int = 1816


#: How each reading of :data:`_READINGS` reads the axis (one table, not one built per reading:
#: a cycle's ``TPX`` is one)
_READERS: Final[dict[str, Callable[[Axis], float]]] = {
    "TP": lambda ax: ax.tp, "TD": lambda ax: ax.aux, "TE": lambda ax: round(ax.te), "RP": lambda ax: ax.rp,
    "TV": lambda ax: ax.tv(), "TT": lambda ax: ax.volts, "SC": lambda ax: ax.sc, "TS": lambda ax: ax.ts(),
}

#: ``parse_command`` memoised: a command is a frozen value of its text alone, and the host
#: repeats the same few texts every cycle (``TPX``, ``PA n`` while the sled stands); a text
#: that does not parse raises each time, as before (errors are not cached)
_parse = functools.lru_cache(maxsize=1024)(parse_command)


@functools.lru_cache(maxsize=4096)
def _formatted(value: float, fmt: NumberFormat, leading_zeros: bool) -> Data:
    """The data reply of a number: ``Data(format_number(value, fmt, leading_zeros=...))``,
    memoised (a standing sled's ``TPX`` every cycle). Keys equal as numbers print alike
    (0.0 and -0.0 both print as 0)."""
    return Data(format_number(value, fmt, leading_zeros=leading_zeros))


@functools.lru_cache(maxsize=4096)
def _number_field(spec: FieldSpec, number: Num) -> float:
    """A literal field's value: ``coerce(spec, evaluate(number, env))``, which reads nothing of
    the env for a :class:`Num`, memoised (``PA n`` every cycle); a value out of range raises
    each time, as before (errors are not cached)."""
    return coerce(spec, fixed(number.value))


class Interpreter:
    """Executes commands on ``axis`` and ``globals``; ``samples`` counts servo samples (TIME);
    ``reset(factory)`` is RS / ^R^S and ``burn()`` is BN (both owned by the device)."""

    def __init__(
        self,
        axis: Axis,
        globals_: Globals,
        identity: Identity,
        *,
        samples: Callable[[], int],
        reset: Callable[[bool], None],
        burn: Callable[[], None],
    ) -> None:
        self.axis = axis
        self.g = globals_
        self.identity = identity
        self._samples = samples
        self._reset = reset
        self._burn = burn

    # ------------------------------------------------------------------ entry points
    def run_text(self, text: str) -> Reply | Wait:
        """Parse and run one command's text. Nothing raises out of here: a refusal is ``?``
        with its TC; an unexpected error (a bug) is logged in one line and refused with TC 1."""
        try:
            return self._run(_parse(text))
        except CommandError as exc:
            self.g.tc = exc.tc
            return ERROR
        except Exception as exc:
            log.error("galil1816: %r failed inside the emulator: %s: %s", text[:80], type(exc).__name__, exc)
            self.g.tc = ErrorCode.UNRECOGNIZED
            return ERROR

    def download(self, item: Download) -> Reply:
        """The end of a ``DL``: an empty program is accepted (``:``); any program line finds
        no program memory (``?``, TC 60)."""
        return self.refuse(NO_PROGRAM_SPACE) if item.lines else OK

    def refuse(self, tc: int) -> Reply:
        """Answer ``?`` with ``tc`` (framing-level errors such as TC 5, input buffer full)."""
        self.g.tc = tc
        return ERROR

    # ------------------------------------------------------------------ dispatch
    def _run(self, cmd: object) -> Reply | Wait:
        if isinstance(cmd, FieldCommand):
            return self._fields(cmd)
        if isinstance(cmd, MaskCommand):
            return self._mask(cmd)
        if isinstance(cmd, Message):
            text = render_message(cmd, self, self.g.vf, leading_zeros=self._lz0)
            return Data(text, newline=cmd.newline)
        if isinstance(cmd, Assign):
            return self._assign(cmd)
        if isinstance(cmd, Program):
            if cmd.mnemonic == "XQ":
                raise CommandError(NO_LABEL, "no program in memory (this emulator stores none)")
            return OK  # a DL outside the framer (run_text("DL")): an empty download
        if isinstance(cmd, Control):
            if cmd.name == "^R^V":
                return Data(self.identity.revision)
            self._reset(True)  # ^R^S: master reset to factory defaults
            return OK
        return OK  # Empty, Comment

    @property
    def _lz0(self) -> bool:
        return self.g.lz == 0

    def _format(self, value: float, fmt: ReplyFormat) -> str:
        number = self.g.pf if fmt == "PF" else self.g.vf if fmt == "VF" else fmt
        assert isinstance(number, NumberFormat)
        return format_number(value, number, leading_zeros=self._lz0)

    def _value(self, expr: Expr) -> float:
        return evaluate(expr, self)

    # ------------------------------------------------------------------ field commands
    def _fields(self, cmd: FieldCommand) -> Reply | Wait:
        spec = COMMANDS[cmd.mnemonic]
        if spec.kind is Kind.AXIS:
            fields = cmd.fields
            if len(fields) > 1 and any(f is not None for f in fields[1:]):
                raise CommandError(ErrorCode.OPERAND, f"{cmd.mnemonic}: the DMC-1816 has axis A only")
            if not fields or fields[0] is None:
                return OK
            first = fields[0]
            if type(first) is Num:
                self.axis.set(cmd.mnemonic, _number_field(spec.fields[0], first))
                return OK
            if isinstance(first, Query):
                if not spec.queryable:
                    raise CommandError(ErrorCode.QUESTION_MARK, f"{cmd.mnemonic} cannot be interrogated")
                return Data(self._format(self.axis.query(cmd.mnemonic), spec.fields[0].fmt))
            self.axis.set(cmd.mnemonic, coerce(spec.fields[0], self._value(first)))
            return OK
        handler: Callable[[FieldCommand], Reply | Wait] = getattr(self, f"_cmd_{cmd.mnemonic}", self._setting)
        if len(cmd.fields) > max(1, len(spec.fields)):
            raise CommandError(ErrorCode.OPERAND, f"{cmd.mnemonic} takes {len(spec.fields)} fields")
        return handler(cmd)

    def _numbers(self, cmd: FieldCommand) -> list[float | None]:
        """Evaluate and range-check the fields of a non-axis command (None = unchanged)."""
        spec = COMMANDS[cmd.mnemonic]
        out: list[float | None] = []
        for i, f in enumerate(cmd.fields):
            if f is None:
                out.append(None)
            elif isinstance(f, Query):
                raise CommandError(ErrorCode.QUESTION_MARK, f"? not valid in {cmd.mnemonic}")
            else:
                out.append(coerce(spec.fields[i], self._value(f)))
        return out

    def _setting(self, cmd: FieldCommand) -> Reply:
        """TM, PF, VF, LZ, EO, CW, CN: set, or report with ``?``."""
        spec = COMMANDS[cmd.mnemonic]
        current = self._global_values(cmd.mnemonic)
        if cmd.fields and cmd.fields[0] is QUERY:
            return Data(",".join(self._format(v, spec.fields[i].fmt) for i, v in enumerate(current)))
        values = self._numbers(cmd)
        merged = [v if v is not None else current[i] for i, v in enumerate(values)] + current[len(values):]
        self._store_globals(cmd.mnemonic, merged)
        return OK

    def _global_values(self, mnemonic: str) -> list[float]:
        g = self.g
        table: dict[str, list[float]] = {
            "TM": [g.tm], "PF": [g.pf.as_value()], "VF": [g.vf.as_value()], "LZ": [g.lz],
            "EO": [g.eo], "CW": list(g.cw), "CN": list(self.axis.cn),
        }
        return table[mnemonic]

    def _store_globals(self, mnemonic: str, values: list[float]) -> None:
        g = self.g
        if mnemonic == "TM":
            g.tm = values[0]
            self.axis.set_sample_time(g.tm / 1e6)
        elif mnemonic in ("PF", "VF"):
            fmt = NumberFormat.from_value(values[0])
            if mnemonic == "PF":
                g.pf = fmt
            else:
                g.vf = fmt
        elif mnemonic == "LZ":
            g.lz = values[0]
        elif mnemonic == "EO":
            g.eo = values[0]
        elif mnemonic == "CW":
            g.cw = values
        else:
            self.axis.cn = values

    def _cmd_TC(self, cmd: FieldCommand) -> Reply:
        """TC / TC0 / TC ? -> the code, TC1 -> code and text; reading clears it (ref §1.5)."""
        with_text = bool(cmd.fields) and cmd.fields[0] is not QUERY and self._numbers(cmd)[0] == 1
        code, self.g.tc = self.g.tc, 0
        return Data(format_tc1(code) if with_text else self._format(code, INTEGER))

    def _cmd_TB(self, cmd: FieldCommand) -> Reply:
        """TB: bit 0 echo on; bits 1 (DPRAM polling) and 6 (data record) stay 0 here."""
        return Data(self._format(int(self.g.eo == 1), INTEGER))

    def _cmd_AB(self, cmd: FieldCommand) -> Reply:
        self._numbers(cmd)  # AB / AB0 / AB1: no programs to abort, so all the same
        self.axis.abort()
        return OK

    def _cmd_RS(self, cmd: FieldCommand) -> Reply:
        values = self._numbers(cmd)
        self._reset(bool(values) and values[0] == -1)
        return OK

    def _cmd_BN(self, cmd: FieldCommand) -> Wait:
        self._burn()
        return Wait("ms", 1000.0)  # BN holds its ':' about a second (ref §1.2)

    def _cmd_WT(self, cmd: FieldCommand) -> Reply | Wait:
        values = self._numbers(cmd)
        return Wait("ms", values[0] or 0.0) if values else OK

    def _cmd_TI(self, cmd: FieldCommand) -> Reply:
        """TI / TI0: the byte of inputs IN1..IN8 (bit n-1 = IN n)."""
        self._numbers(cmd)  # bank 0 only (range checked: TI1 is TC 6)
        return Data(format_number(self.g.inputs, TI_FORMAT, leading_zeros=self._lz0))

    def _cmd_HX(self, cmd: FieldCommand) -> Reply:
        self._numbers(cmd)  # no embedded threads run here; halting none is fine
        return OK

    # ------------------------------------------------------------------ masks, assignments
    def _mask(self, cmd: MaskCommand) -> Reply | Wait:
        if cmd.axes.strip("A"):
            raise CommandError(ErrorCode.OPERAND, f"{cmd.mnemonic}{cmd.axes}: the DMC-1816 has axis A only")
        spec = COMMANDS[cmd.mnemonic]
        if spec.returns_data:
            value, fmt = self._reading(cmd.mnemonic), spec.fmt  # self._format, with its memo
            number = self.g.pf if fmt == "PF" else self.g.vf if fmt == "VF" else fmt
            assert isinstance(number, NumberFormat)
            return _formatted(value, number, self._lz0)
        ax = self.axis
        if cmd.mnemonic in ("AM", "MC"):
            if ax.pt:
                raise CommandError(ErrorCode.WHILE_RUNNING, f"{cmd.mnemonic} is not valid in PT mode")
            return Wait("motion" if cmd.mnemonic == "AM" else "in_position", ax.settings["TW"])
        actions: dict[str, Callable[[], None]] = {
            "BG": ax.begin, "ST": ax.stop, "MO": ax.motor_off, "SH": ax.servo_here,
        }
        action = actions.get(cmd.mnemonic)
        if action is not None:
            action()
        else:
            ax.arm(cmd.mnemonic)  # HM, FE, FI
        return OK

    def _reading(self, mnemonic: str) -> float:
        return float(_READERS[mnemonic](self.axis))

    def _assign(self, cmd: Assign) -> Reply:
        value = cmd.value
        if isinstance(value, Query):
            return Data(self._format(self.variable(cmd.name), "VF"))
        if cmd.name not in self.g.variables and len(self.g.variables) >= MAX_VARIABLES:
            raise CommandError(67, "too many variables")
        number = pack_string(value) if isinstance(value, str) else self._value(value)
        self.g.variables[cmd.name] = number
        return OK

    # ------------------------------------------------------------------ Env (expressions)
    def variable(self, name: str) -> float:
        try:
            return self.g.variables[name]
        except KeyError:
            raise CommandError(ErrorCode.UNRECOGNIZED, f"variable {name!r} is not defined") from None

    def operand(self, name: str, axis: str | None) -> float:
        g, ax = self.g, self.axis
        controller: dict[str, Callable[[], float]] = {
            "TIME": lambda: float(self._samples()), "TC": lambda: float(g.tc), "TM": lambda: g.tm,
            "LZ": lambda: g.lz, "EO": lambda: g.eo, "CW": lambda: g.cw[0], "TB": lambda: float(g.eo == 1),
            "BN": lambda: float(self.identity.serial),
        }
        if name in controller and axis is None:
            return controller[name]()
        if name == "TI" and axis in (None, "0"):
            return float(g.inputs)
        if name in ("XQ", "HX") and axis is not None and axis.isdigit():
            return -1.0 if name == "XQ" else 0.0  # no thread is running
        if axis != "A":
            raise CommandError(ErrorCode.OPERAND, f"operand _{name}{axis or ''} is not valid here")
        flags: dict[str, Callable[[], bool]] = {
            "BG": lambda: ax.moving, "MO": lambda: not ax.motor_on, "HM": ax.home_input,
            "LF": lambda: not ax.forward_limit(), "LR": lambda: not ax.reverse_limit(),
        }
        if name in flags:
            return float(flags[name]())
        if name in _READINGS:
            return self._reading(name)
        spec = COMMANDS.get(name)
        if spec is not None and spec.kind is Kind.AXIS:
            return ax.query(name)
        raise CommandError(ErrorCode.OPERAND, f"unknown operand _{name}{axis}")

    def element(self, array: str, index: int) -> float:
        raise CommandError(ErrorCode.UNDEFINED_ARRAY, f"array {array!r} is not defined (no DM here)")

    def function(self, name: str, arg: float) -> float:
        if name == "IN":
            if arg != int(arg) or not 1 <= arg <= INPUTS:
                raise CommandError(ErrorCode.RANGE, f"@IN[{arg:g}]: inputs are 1..{INPUTS}")
            return float(self.g.inputs >> (int(arg) - 1) & 1)
        io: dict[str, float] = {"AN": 0.0, "OUT": 0.0}  # no analog inputs, outputs off
        if name in io:
            return io[name]
        raise CommandError(ErrorCode.BAD_FUNCTION, f"unknown function @{name}")
