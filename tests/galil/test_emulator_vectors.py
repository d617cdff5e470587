"""Every test vector of ref §7 against the emulator over TCP, byte for byte.

Each vector runs on a fresh emulator (real time, 127.0.0.1, ephemeral port). Replies are read
with ``readexactly``, so a wrong, missing or extra byte misaligns the stream and fails; every
script ends with the empty command (#30), which must then read exactly ``:``. Vectors whose
reply depends on motion settling (#14 after the move, #21 after homing) poll until the
reply is exact. Motion vectors use a configuration that homes in well under a second.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractAsyncContextManager

import pytest

from emulators.galil1816.device import RAIL_TUNING, EmulatorConfig
from tests.galil.conftest import Emu

FAST = EmulatorConfig(
    start_m=0.03, burned={**RAIL_TUNING, "HV": 5000, "AC": 2_560_000, "DC": 2_560_000}
)
ON_FORWARD_LIMIT = EmulatorConfig(start_m=4.135)  # between the forward switch and the hard stop

# A script is a list of steps: (bytes sent, bytes expected) or ("poll", sent, wanted).
Step = tuple[bytes, bytes] | tuple[str, bytes, bytes]
VECTORS: dict[int, tuple[EmulatorConfig | None, list[Step]]] = {
    1: (None, [(b"SHA\r", b":")]),
    2: (None, [(b"TPA\r", b" 0\r\n:")]),
    3: (None, [(b"DPA=314500\r", b":"), (b"TPA\r", b" 314500\r\n:")]),
    4: (None, [(b"DPA=314500\r", b":"), (b"MG _TPA\r", b" 314500.0000\r\n:")]),
    5: (None, [(b"bg\r", b"?")]),
    6: (None, [(b"bg\r", b"?"), (b"TC1\r", b"1 Unrecognized command\r\n:")]),
    7: (None, [(b"bg\r", b"?"), (b"TC1\r", b"1 Unrecognized command\r\n:"), (b"TC\r", b" 0\r\n:")]),
    8: (None, [(b"XYZ\r", b"?"), (b"TC1\r", b"1 Unrecognized command\r\n:")]),
    9: (None, [(b"ACA=20000\r", b":"), (b"ACA=?\r", b" 19456\r\n:")]),
    10: (None, [(b"SPA=50000\r", b":"), (b"SP ?\r", b" 50000\r\n:")]),
    11: (None, [(b"SPA=16000000\r", b"?"), (b"TC1\r", b"6 Number out of range\r\n:")]),
    12: (None, [(b"MOA\r", b":"), (b"PRA=1000\r", b":"), (b"BGA\r", b"?"),
                (b"TC1\r", b"20 Begin not valid with motor off\r\n:")]),
    13: (None, [(b"MOA\r", b":"), (b"SHA;PRA=1000;BGA\r", b":::")]),
    14: (FAST, [(b"SHA;PRA=1000;BGA\r", b":::"), ("poll", b"TPA;TEA\r", b" 1000\r\n: 0\r\n:")]),
    15: (None, [(b"PRA=20000;BGA\r", b"::"), (b"MG _BGA\r", b" 1.0000\r\n:"),
                ("poll", b"MG _BGA\r", b" 0.0000\r\n:")]),
    16: (None, [(b"JGA=-5000;BGA\r", b"::"), (b"SCA\r", b" 0\r\n:"), (b"STA\r", b":"),
                ("poll", b"SCA\r", b" 4\r\n:")]),
    17: (None, [(b"JGA=-5000\r", b":"), (b"MG _SPA\r", b" 5000.0000\r\n:")]),
    18: (None, [(b"TSA\r", b" 15\r\n:"), (b"MOA\r", b":"), (b"TSA\r", b" 47\r\n:"), (b"SHA\r", b":"),
                (b"JGA=5000;BGA\r", b"::"), (b"TSA\r", b" 143\r\n:"), (b"STA\r", b":")]),
    19: (ON_FORWARD_LIMIT, [(b"MG _LFA\r", b" 0.0000\r\n:"), (b"PRA=1000;BGA\r", b":?"),
                            (b"TC1\r", b"22 Begin not possible due to Limit Switch\r\n:")]),
    20: (ON_FORWARD_LIMIT, [(b"PRA=-1000;BGA\r", b"::"), (b"MG _BGA\r", b" 1.0000\r\n:")]),
    21: (FAST, [(b"HMA;BGA\r", b"::"), (b"MG _BGA\r", b" 1.0000\r\n:"),
                ("poll", b"MG _BGA\r", b" 0.0000\r\n:"), (b"SCA\r", b" 10\r\n:"),
                ("poll", b"TPA\r", b" 0\r\n:")]),
    22: (None, [(b"MG _HMA\r", b" 1.0000\r\n:")]),
    23: (None, [(b"PTA=1\r", b":"), (b"PAA=50000\r", b":"), (b"MG _BGA\r", b" 1.0000\r\n:"),
                (b"PAA=20000\r", b":"), (b"STA\r", b":"), (b"PT ?\r", b" 0\r\n:")]),
    24: (None, [(b'MG "RAIL READY"\r', b"RAIL READY\r\n:")]),
    25: (None, [(b"x=5\r", b":"), (b"x=?\r", b" 5.0000\r\n:")]),
    26: (None, [(b"\x12\x16\r", b"DMC1816 Rev 1.1a\r\n:")]),
    27: (None, [(b"ERA=?\r", b" 16384\r\n:"), (b"OEA=?\r", b" 0\r\n:")]),
    28: (None, [(b"DPA=314500\r", b":"), (b"TPX\r", b" 314500\r\n:"), (b"TPA\r", b" 314500\r\n:")]),
    29: (None, [(b"OEA=1;JGA=5000;BGA\r", b":::"), (b"AB\r", b":"), (b"SCA\r", b" 7\r\n:"),
                (b"MG _MOA\r", b" 1.0000\r\n:")]),
    30: (None, [(b"\r", b":")]),
}


@pytest.mark.parametrize("number", sorted(VECTORS))
async def test_vector_over_tcp(
    number: int, emulator: Callable[..., AbstractAsyncContextManager[Emu]]
) -> None:
    config, script = VECTORS[number]
    async with emulator(config) as emu:
        client = await emu.client()
        try:
            for step in script:
                if step[0] == "poll":
                    _, sent, wanted = step
                    assert isinstance(sent, bytes) and isinstance(wanted, bytes)
                    await client.poll(sent, wanted)
                else:
                    sent, expected = step
                    assert isinstance(sent, bytes)
                    await client.send(sent)
                    await client.expect(expected)
            await client.send(b"\r")
            await client.expect(b":")
        finally:
            await client.aclose()


def test_every_reference_vector_is_covered() -> None:
    assert sorted(VECTORS) == list(range(1, 31))
