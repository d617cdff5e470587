"""The interpreter's replies: formats (PF, VF, LZ), MG, variables, TC/TB, resets, waits."""

from __future__ import annotations

import pytest

from emulators.galil1816.device import EmulatorConfig
from tests.galil.simdev import Sim, simulate


def run(*texts: str, config: EmulatorConfig | None = None) -> list[bytes]:
    async def body(sim: Sim) -> list[bytes]:
        return await sim.exs(*texts)

    return simulate(body, config)


@pytest.mark.parametrize(
    ("texts", "last"),
    [
        (["LZ 0", "TP"], b"0000000000\r\n:"),
        (["PF 5.2", "TP"], b" 0.00\r\n:"),
        (["DP 21", "PF -5.2", "TP"], b"$00015.00\r\n:"),  # ref §1.3
        (["VF 2.1", "MG 3.14159"], b" 3.1\r\n:"),
        (["VF 2.4", "MG 1000"], b" 99.9999\r\n:"),  # clamped
        (["x=5", 'MG "x=",x{F4.2}'], b"x=0005.00\r\n:"),
        (["x=5", "MG x{Z4.2}"], b" 5.00\r\n:"),
        (["x=255", "MG x{$2.0}"], b"$FF\r\n:"),
        (["MG {^65}{^66}"], b"AB\r\n:"),
        (['MG "a"{N}'], b"a:"),
        (['s="RAIL"', "MG s{S4}"], b"RAIL\r\n:"),
        (["MG 1+2*3"], b" 9.0000\r\n:"),  # left to right
        (["MG 1,2"], b" 1.0000 2.0000\r\n:"),
        (["DP -10", "TP"], b" -10\r\n:"),
        (["MG @SIN[270]"], b" -1.0000\r\n:"),
        (["MG TIME>=0"], b" 1.0000\r\n:"),
        (["TB"], b" 1\r\n:"),
        (["EO 0", "TB"], b" 0\r\n:"),
        (["TM ?"], b" 1000\r\n:"),
        (["CN ?"], b" -1, -1, -1, 0, 0\r\n:"),
        (["KP ?"], b" 30.00\r\n:"),
        (["TL ?"], b" 9.9982\r\n:"),
        (["TT"], b" 0.0000\r\n:"),
        (["MG _BN"], b" 1816.0000\r\n:"),
        (["MG _XQ0"], b" -1.0000\r\n:"),
        (["NO comment; still a comment? no: split"], b":"),
        (["'comment;x"], b":"),
        (["PR ,?"], b"?"),
        (["x=1;MG x"], b"?"),  # the codec splits lines; a ';' inside one command text is an error
    ],
)
def test_replies(texts: list[str], last: bytes) -> None:
    assert run(*texts)[-1] == last


@pytest.mark.parametrize(
    ("text", "tc"),
    [("SP ,5", 4), ("TP B", 4), ("IP ?", 51), ("MG y", 1), ("MG _QQA", 4), ("MG _TPB", 4), ("MG a[1]", 82),
     ("MG @AN[1]+@FOO[1]", 57), ("TC 2", 6), ("PF 11", 6), ("MT 2", 7), ("CN 0", 6), ("TC ,1", 4)],
)
def test_refusals_set_tc(text: str, tc: int) -> None:
    assert run(text, "TC") == [b"?", f" {tc}\r\n:".encode()]


def test_tc_is_read_and_clear_but_the_operand_is_not() -> None:
    assert run("bg", "MG _TC", "MG _TC", "TC", "TC") == [
        b"?", b" 1.0000\r\n:", b" 1.0000\r\n:", b" 1\r\n:", b" 0\r\n:"]


def test_reset_burn_and_master_reset() -> None:
    out = run("SP 1234", "DP 500", "RS", "SP ?", "TP", "SP 1234", "BN", "RS", "SP ?",
              "\x12\x13", "KP ?", "SP ?")
    assert out == [b":", b":", b":", b" 25000\r\n:", b" 0\r\n:", b":", b":", b":", b" 1234\r\n:", b":",
                   b" 6.00\r\n:", b" 25000\r\n:"]


def test_waits_hold_the_reply_on_the_clock() -> None:
    async def body(sim: Sim) -> tuple[float, float, bytes, float, bytes]:
        clock = sim.device.clock
        t0 = clock.now()
        await sim.ex("WT 250")
        wt = clock.now() - t0
        await sim.exs("PR 30000", "BG")
        t1 = clock.now()
        am = await sim.ex("AM")
        am_s = clock.now() - t1
        sim.device.set_fault("encoder_stuck")
        await sim.exs("TW 300", "PR 1000", "BG")
        t2 = clock.now()
        await sim.ex("MC")
        return wt, am_s, am, clock.now() - t2, await sim.ex("SC")

    wt, am_s, am, mc_s, sc = simulate(body)
    assert wt == pytest.approx(0.25, abs=0.002)
    assert am == b":" and 30000 / 25000 < am_s < 30000 / 25000 + 0.3
    assert mc_s == pytest.approx(0.3, abs=0.01) and sc == b" 99\r\n:"  # TW expired


def test_am_and_mc_are_not_valid_in_pt_mode() -> None:
    assert run("PT 1", "AM", "TC") == [b":", b"?", b" 7\r\n:"]


def test_pa_in_pt_mode_with_the_motor_off() -> None:
    assert run("MO", "PT 1", "PA 10", "TC") == [b":", b":", b"?", b" 20\r\n:"]
