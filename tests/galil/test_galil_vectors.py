"""Every test vector of ref §7 at codec level: the host's bytes frame and parse to the
commands meant, the host can build those bytes from values, the device's reply bytes are
what the codec's formatters produce, and the host's reply framer reads them back.

(The same vectors run against the emulator over TCP in tests/galil/test_emulator_vectors.py.)
"""

from __future__ import annotations

import pytest

from wamcell.protocols.galil import (
    ERROR,
    OK,
    PF_DEFAULT,
    QUERY,
    VF_DEFAULT,
    Assign,
    CommandFramer,
    Control,
    Data,
    Empty,
    FieldCommand,
    MaskCommand,
    Message,
    RawCommand,
    Reply,
    ReplyFramer,
    Text,
    Value,
    encode_line,
    encode_reply,
    format_number,
    format_tc1,
    parse_command,
    parse_numbers,
    parse_tc1,
)
from wamcell.protocols.galil.commands import COMMANDS, coerce
from wamcell.protocols.galil.expr import Num, Operand
from wamcell.protocols.galil.grammar import Command
from wamcell.protocols.galil.tables import INTEGER

A = "A"


def _explicit(mn: str, value: object) -> FieldCommand:
    return FieldCommand(mn, (QUERY if value == "?" else Num(float(value)),), explicit=True)  # type: ignore[arg-type]


def _data_pf(v: float) -> Data:
    return Data(format_number(v, PF_DEFAULT))


def _data_vf(v: float) -> Data:
    return Data(format_number(v, VF_DEFAULT))


# (vector #, bytes sent, commands they parse to, replies, bytes received)
VECTORS: list[tuple[int, bytes, list[Command], list[Reply], bytes]] = [
    (1, b"SHA\r", [MaskCommand("SH", A)], [OK], b":"),
    (2, b"TPA\r", [MaskCommand("TP", A)], [_data_pf(0)], b" 0\r\n:"),
    (3, b"DPA=314500\r", [_explicit("DP", 314500)], [OK], b":"),
    (3, b"TPA\r", [MaskCommand("TP", A)], [_data_pf(314500)], b" 314500\r\n:"),
    (4, b"MG _TPA\r", [Message((Value(Operand("TP", A)),))], [_data_vf(314500)], b" 314500.0000\r\n:"),
    (6, b"TC1\r", [FieldCommand("TC", (Num(1),))], [Data(format_tc1(1))], b"1 Unrecognized command\r\n:"),
    (7, b"TC\r", [FieldCommand("TC")], [Data(format_number(0, INTEGER))], b" 0\r\n:"),
    (9, b"ACA=20000\r", [_explicit("AC", 20000)], [OK], b":"),
    (9, b"ACA=?\r", [_explicit("AC", "?")], [Data(format_number(19456, INTEGER))], b" 19456\r\n:"),
    (10, b"SPA=50000\r", [_explicit("SP", 50000)], [OK], b":"),
    (10, b"SP ?\r", [FieldCommand("SP", (QUERY,))], [Data(" 50000")], b" 50000\r\n:"),
    (11, b"SPA=16000000\r", [_explicit("SP", 16000000)], [ERROR], b"?"),
    (11, b"TC1\r", [FieldCommand("TC", (Num(1),))], [Data(format_tc1(6))], b"6 Number out of range\r\n:"),
    (12, b"MOA\r", [MaskCommand("MO", A)], [OK], b":"),
    (12, b"PRA=1000\r", [_explicit("PR", 1000)], [OK], b":"),
    (12, b"BGA\r", [MaskCommand("BG", A)], [ERROR], b"?"),
    (12, b"TC1\r", [FieldCommand("TC", (Num(1),))], [Data(format_tc1(20))],
     b"20 Begin not valid with motor off\r\n:"),
    (13, b"SHA;PRA=1000;BGA\r", [MaskCommand("SH", A), _explicit("PR", 1000), MaskCommand("BG", A)],
     [OK, OK, OK], b":::"),
    (14, b"TPA;TEA\r", [MaskCommand("TP", A), MaskCommand("TE", A)], [_data_pf(1000), _data_pf(0)],
     b" 1000\r\n: 0\r\n:"),
    (15, b"MG _BGA\r", [Message((Value(Operand("BG", A)),))], [_data_vf(1)], b" 1.0000\r\n:"),
    (15, b"MG _BGA\r", [Message((Value(Operand("BG", A)),))], [_data_vf(0)], b" 0.0000\r\n:"),
    (16, b"JGA=-5000;BGA\r", [_explicit("JG", -5000), MaskCommand("BG", A)], [OK, OK], b"::"),
    (16, b"SCA\r", [MaskCommand("SC", A)], [Data(format_number(0, INTEGER))], b" 0\r\n:"),
    (16, b"STA\r", [MaskCommand("ST", A)], [OK], b":"),
    (16, b"SCA\r", [MaskCommand("SC", A)], [Data(format_number(4, INTEGER))], b" 4\r\n:"),
    (17, b"MG _SPA\r", [Message((Value(Operand("SP", A)),))], [_data_vf(5000)], b" 5000.0000\r\n:"),
    (18, b"TSA\r", [MaskCommand("TS", A)], [Data(format_number(15, INTEGER))], b" 15\r\n:"),
    (19, b"MG _LFA\r", [Message((Value(Operand("LF", A)),))], [_data_vf(0)], b" 0.0000\r\n:"),
    (19, b"PRA=1000;BGA\r", [_explicit("PR", 1000), MaskCommand("BG", A)], [OK, ERROR], b":?"),
    (19, b"TC1\r", [FieldCommand("TC", (Num(1),))], [Data(format_tc1(22))],
     b"22 Begin not possible due to Limit Switch\r\n:"),
    (20, b"PRA=-1000;BGA\r", [_explicit("PR", -1000), MaskCommand("BG", A)], [OK, OK], b"::"),
    (21, b"HMA;BGA\r", [MaskCommand("HM", A), MaskCommand("BG", A)], [OK, OK], b"::"),
    (21, b"SCA\r", [MaskCommand("SC", A)], [Data(format_number(10, INTEGER))], b" 10\r\n:"),
    (22, b"MG _HMA\r", [Message((Value(Operand("HM", A)),))], [_data_vf(1)], b" 1.0000\r\n:"),
    (23, b"PTA=1\r", [_explicit("PT", 1)], [OK], b":"),
    (23, b"PAA=50000\r", [_explicit("PA", 50000)], [OK], b":"),
    (23, b"PAA=20000\r", [_explicit("PA", 20000)], [OK], b":"),
    (24, b'MG "RAIL READY"\r', [Message((Text("RAIL READY"),))], [Data("RAIL READY")], b"RAIL READY\r\n:"),
    (25, b"x=5\r", [Assign("x", Num(5))], [OK], b":"),
    (25, b"x=?\r", [Assign("x", QUERY)], [_data_vf(5)], b" 5.0000\r\n:"),
    (26, b"\x12\x16\r", [Control("^R^V")], [Data("DMC1816 Rev 1.0a")], b"DMC1816 Rev 1.0a\r\n:"),
    (27, b"ERA=?\r", [_explicit("ER", "?")], [Data(format_number(16384, INTEGER))], b" 16384\r\n:"),
    (27, b"OEA=?\r", [_explicit("OE", "?")], [Data(format_number(0, INTEGER))], b" 0\r\n:"),
    (28, b"TPX\r", [MaskCommand("TP", A)], [_data_pf(314500)], b" 314500\r\n:"),
    (29, b"AB\r", [FieldCommand("AB")], [OK], b":"),
    (29, b"SCA\r", [MaskCommand("SC", A)], [Data(format_number(7, INTEGER))], b" 7\r\n:"),
    (29, b"MG _MOA\r", [Message((Value(Operand("MO", A)),))], [_data_vf(1)], b" 1.0000\r\n:"),
    (30, b"\r", [Empty()], [OK], b":"),
]

# vectors whose sent bytes the parser must refuse with TC 1 (#5 lower case, #8 unknown)
REFUSED = [(5, b"bg\r"), (8, b"XYZ\r")]


def _frame_and_parse(sent: bytes) -> list[Command]:
    items = CommandFramer().feed(sent)
    assert all(isinstance(i, RawCommand) for i in items)
    return [parse_command(i.text) for i in items if isinstance(i, RawCommand)]


@pytest.mark.parametrize(("n", "sent", "commands", "replies", "received"), VECTORS)
def test_device_side_parses_sent_bytes(
    n: int, sent: bytes, commands: list[Command], replies: list[Reply], received: bytes
) -> None:
    assert _frame_and_parse(sent) == commands, f"vector {n}"


@pytest.mark.parametrize(("n", "sent", "commands", "replies", "received"), VECTORS)
def test_host_builds_sent_bytes(
    n: int, sent: bytes, commands: list[Command], replies: list[Reply], received: bytes
) -> None:
    # X is canonicalised to A when printed, so #28 is built as TPA (same command, ref §1.1)
    assert encode_line(commands) == sent.replace(b"TPX", b"TPA"), f"vector {n}"


@pytest.mark.parametrize(("n", "sent", "commands", "replies", "received"), VECTORS)
def test_device_reply_bytes(
    n: int, sent: bytes, commands: list[Command], replies: list[Reply], received: bytes
) -> None:
    assert b"".join(encode_reply(r) for r in replies) == received, f"vector {n}"


@pytest.mark.parametrize(("n", "sent", "commands", "replies", "received"), VECTORS)
def test_host_reads_reply_bytes_in_any_chunking(
    n: int, sent: bytes, commands: list[Command], replies: list[Reply], received: bytes
) -> None:
    whole = ReplyFramer().feed(received)
    assert whole == replies, f"vector {n}"
    framer = ReplyFramer()
    one_by_one = [item for b in received for item in framer.feed(bytes([b]))]
    assert one_by_one == replies


@pytest.mark.parametrize(("n", "sent"), REFUSED)
def test_refused_vectors_raise_tc1(n: int, sent: bytes) -> None:
    from wamcell.protocols.galil import CommandError

    with pytest.raises(CommandError) as info:
        _frame_and_parse(sent)
    assert info.value.tc == 1


def test_quantisation_and_range_vectors() -> None:
    assert coerce(COMMANDS["AC"].fields[0], 20000) == 19456  # #9
    from wamcell.protocols.galil import CommandError

    with pytest.raises(CommandError) as info:  # #11
        coerce(COMMANDS["SP"].fields[0], 16_000_000)
    assert info.value.tc == 6
    assert coerce(COMMANDS["SP"].fields[0], -5000) == 5000  # negative SP taken as absolute


def test_host_side_values_of_replies() -> None:
    assert parse_numbers(" 1000") == (1000.0,)
    assert parse_numbers(" 314500.0000") == (314500.0,)
    assert parse_tc1("1 Unrecognized command") == (1, "Unrecognized command")
    assert parse_tc1("1       Unrecognized command") == (1, "Unrecognized command")
    assert parse_tc1("22\tBegin not possible due to Limit Switch")[0] == 22
    assert parse_numbers(" 200, -10, 0, -110") == (200, -10, 0, -110)
    assert parse_numbers("200,1000,400,600") == (200, 1000, 400, 600)
    assert parse_numbers(" 10 15") == (10, 15)
    assert parse_numbers("$00015.00") == (21,)
