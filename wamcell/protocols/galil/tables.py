"""The Galil DMC tables as data: error codes (TC), stop codes (SC), axis letters, number formats.

Everything here is plain data plus tiny pure lookups; the command table lives in
:mod:`wamcell.protocols.galil.commands`. Facts from ../shared/reference/galil-protocol.md
(cited as "ref §n").
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

from wamcell.errors import ProtocolError


class CommandError(ProtocolError):
    """A command the controller would answer with ``?``.

    ``tc`` is the Galil error code (ref §1.5) the device side stores for ``TC``; the message
    says what was wrong with the text. Raised by the codec's parser and evaluator; the
    emulator turns it into a ``?`` on the wire, never into a crash (STYLE 4).
    """

    def __init__(self, tc: int, message: str) -> None:
        super().__init__(f"{message} (TC {tc}: {tc_text(tc)})")
        self.tc = tc
        self.detail = message


#: TC codes -> text (ref §1.5, DMC-41x3 table that also applies to DMC1806). Text exactly as
#: the controller prints it after the code in a ``TC1`` reply.
TC_TEXT: Final = MappingProxyType(
    {
        0: "No error",
        1: "Unrecognized command",
        2: "Command only valid from program",
        3: "Command not valid in program",
        4: "Operand error",
        5: "Input buffer full",
        6: "Number out of range",
        7: "Command not valid while running",
        8: "Command not valid while not running",
        9: "Variable error",
        10: "Empty program line or undefined label",
        11: "Invalid label or line number",
        12: "Subroutine more than 16 deep",
        13: "JG only valid when running in jog mode",
        14: "EEPROM check sum error",
        15: "EEPROM write error",
        16: "IP incorrect sign during position move or IP given during forced deceleration",
        17: "ED, BN and DL not valid while program running",
        18: "Command not valid when contouring",
        19: "Application strand already executing",
        20: "Begin not valid with motor off",
        21: "Begin not valid while running",
        22: "Begin not possible due to Limit Switch",
        24: "Begin not valid because no sequence defined",
        28: "S operand not valid",
        29: "Not valid during coordinated move",
        30: "Sequence Segment Too Short",
        31: "Total move distance in a sequence > 2 billion",
        32: "Segment buffer full",
        33: "VP or CR commands cannot be mixed with LI commands",
        39: "No time specified",
        41: "Contouring record range error",
        42: "Contour data being sent too slowly",
        46: "Gear axis both master and follower",
        50: "Not enough fields",
        51: "Question mark not valid",
        52: 'Missing " or string too long',
        53: "Error in {}",
        54: "Question mark part of string",
        55: "Missing [ or []",
        56: "Array index invalid or out of range",
        57: "Bad function or array",
        58: "Bad command response (i.e. _GNX)",
        59: "Mismatched parentheses",
        60: "Download error - line too long or too many lines",
        61: "Duplicate or bad label",
        62: "Too many labels",
        63: "IF statement without ENDIF",
        66: "Array space full",
        67: "Too many arrays or variables",
        80: "Record mode already running",
        81: "No array or source specified",
        82: "Undefined Array",
        83: "Not a valid number",
        84: "Too many elements",
        90: "Only A B C D valid operand",
        97: "Bad Binary Command Format",
        98: "Binary Commands not valid in application program",
        99: "Bad binary command number",
        100: "Not valid when running ECAM",
        101: "Improper index into ET",
        102: "No master axis defined for ECAM",
        103: "Master axis modulus greater than 256 EP value",
        104: "Not valid when axis performing ECAM",
        105: "EB1 command must be given first",
        106: "Privilege Violation",
        118: "Controller has GL1600 not GL1800",
        119: "Not valid for axis configured as stepper",
        131: "Serial Port Timeout",
        132: "Analog port not present",
        134: "MO must be issued first",
        141: "Feature not supported",
        143: "TM timed out",
    }
)


def tc_text(code: int) -> str:
    """The text of TC ``code``; unknown codes get a generic text rather than a KeyError."""
    return TC_TEXT.get(code, f"Error {code}")


def format_tc1(code: int) -> str:
    """The data of a ``TC1`` reply: code, one space, text (ref §7 #6; ref §8 Q11: the
    controller may print several spaces or a tab -- :func:`parse_tc1` accepts any run)."""
    return f"{code} {tc_text(code)}"


def parse_tc1(text: str) -> tuple[int, str]:
    """Split a ``TC1`` reply into (code, text) at the first whitespace run.

    Raises ``ProtocolError`` when the text does not start with a decimal code.
    """
    stripped = text.strip()
    head, _, tail = stripped.partition(" ")
    if "\t" in head:
        head, _, rest = head.partition("\t")
        tail = f"{rest} {tail}".strip()
    if not (head.isascii() and head.isdigit()):
        raise ProtocolError(f"TC1 reply {text!r} does not start with an error code")
    return int(head), tail.strip() or tc_text(int(head))


#: SC stop codes -> meaning (ref §1.6).
SC_TEXT: Final = MappingProxyType(
    {
        0: "Motors are running, independent mode",
        1: "Motors decelerating or stopped at commanded independent position",
        2: "Decelerating or stopped by forward limit switch or soft limit FL",
        3: "Decelerating or stopped by reverse limit switch or soft limit BL",
        4: "Decelerating or stopped by stop command (ST)",
        6: "Stopped by abort input",
        7: "Stopped by abort command (AB)",
        8: "Decelerating or stopped by off on error (OE1)",
        9: "Stopped after finding edge (FE)",
        10: "Stopped after homing (HM) or find index (FI)",
        11: "Stopped by selective abort input",
        12: "Decelerating or stopped by encoder failure (OA1)",
        15: "Amplifier fault",
        16: "Stepper position maintenance error",
        30: "Running in PVT mode",
        31: "PVT mode completed normally",
        32: "PVT mode exited because buffer is empty",
        50: "Contour running",
        51: "Contour stopped",
        60: "ECAM running",
        61: "ECAM stopped",
        99: "MC timeout",
        100: "Motors are running, vector sequence",
        101: "Motors stopped at commanded vector",
    }
)


class StopCode:
    """Names for the SC codes the rail uses (values of :data:`SC_TEXT`)."""

    RUNNING: Final = 0
    AT_TARGET: Final = 1
    FORWARD_LIMIT: Final = 2
    REVERSE_LIMIT: Final = 3
    STOP_COMMAND: Final = 4
    ABORT_INPUT: Final = 6
    ABORT_COMMAND: Final = 7
    OFF_ON_ERROR: Final = 8
    FOUND_EDGE: Final = 9
    HOMED: Final = 10
    AMPLIFIER_FAULT: Final = 15
    MC_TIMEOUT: Final = 99


class ErrorCode:
    """Names for the TC codes the interpreter raises (keys of :data:`TC_TEXT`)."""

    UNRECOGNIZED: Final = 1
    OPERAND: Final = 4
    BUFFER_FULL: Final = 5
    RANGE: Final = 6
    WHILE_RUNNING: Final = 7
    NOT_RUNNING: Final = 8
    VARIABLE: Final = 9
    JOG_ONLY: Final = 13
    BEGIN_MOTOR_OFF: Final = 20
    BEGIN_RUNNING: Final = 21
    BEGIN_LIMIT: Final = 22
    NOT_ENOUGH_FIELDS: Final = 50
    QUESTION_MARK: Final = 51
    QUOTE: Final = 52
    BRACES: Final = 53
    QUESTION_IN_STRING: Final = 54
    BRACKET: Final = 55
    BAD_FUNCTION: Final = 57
    PARENTHESES: Final = 59
    UNDEFINED_ARRAY: Final = 82
    NOT_A_NUMBER: Final = 83
    BAD_AXIS: Final = 90


#: Axis letters in order; X, Y, Z, W are synonyms of A, B, C, D (ref §1.1, S19).
AXES: Final = "ABCDEFGH"
AXIS_ALIASES: Final = MappingProxyType({"X": "A", "Y": "B", "Z": "C", "W": "D"})


def axis_index(letter: str) -> int:
    """0-based index of an axis letter (``A``/``X`` -> 0); ``ProtocolError`` if not one."""
    canon = AXIS_ALIASES.get(letter, letter)
    if len(canon) != 1 or canon not in AXES:
        raise ProtocolError(f"{letter!r} is not an axis letter (A-H or X Y Z W)")
    return AXES.index(canon)


def is_axis_letter(ch: str) -> bool:
    return len(ch) == 1 and (ch in AXES or ch in AXIS_ALIASES)


@dataclass(frozen=True, slots=True)
class NumberFormat:
    """A Galil number format ``m.n``: up to ``m`` integer digits and ``n`` decimals.

    ``hexadecimal`` is the negative-PF/VF form (``PF -5.2`` prints ``$00015.00``, ref §1.3).
    """

    digits: int
    decimals: int
    hexadecimal: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.digits <= 10 or not 0 <= self.decimals <= 4:
            raise ProtocolError(f"number format {self.digits}.{self.decimals} outside 0..10 . 0..4")

    @classmethod
    def from_value(cls, value: float) -> NumberFormat:
        """The format meant by a PF/VF argument such as ``10.4`` or ``-5.2``."""
        hexadecimal = value < 0
        text = f"{abs(value):.4f}".rstrip("0")
        whole, _, frac = text.partition(".")
        decimals = int(frac[:1]) if frac else 0
        return cls(int(whole), decimals, hexadecimal)

    def as_value(self) -> float:
        """The PF/VF argument for this format (inverse of :meth:`from_value`)."""
        value = self.digits + self.decimals / 10
        return -value if self.hexadecimal else value


#: Default position format PF 10.0 and variable format VF 10.4 (ref §1.3).
PF_DEFAULT: Final = NumberFormat(10, 0)
VF_DEFAULT: Final = NumberFormat(10, 4)
#: Fixed formats for replies that ignore PF/VF (ref §1.3: speeds/accels print integers,
#: voltages 4 decimals; gains: the ^R^S example prints ``6.00``, ref §8 Q2).
INTEGER: Final = NumberFormat(10, 0)
VOLTS: Final = NumberFormat(1, 4)
GAIN: Final = NumberFormat(4, 2)
