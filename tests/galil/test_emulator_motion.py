"""Motion of the emulated rail on simulated time: homing, PT tracking, limits, errors, faults."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from emulators.galil1816.device import RAIL_TUNING, EmulatorConfig
from emulators.galil1816.geometry import COUNTS_PER_M, TrackGeometry
from tests.galil.simdev import Sim, simulate

GEOM = TrackGeometry()


def cfg(**burned: float) -> dict[str, float]:
    return {**RAIL_TUNING, **burned}


# ---------------------------------------------------------------------------- homing

def _home_from(x0: float) -> tuple[bytes, bytes, int, float, float]:
    async def body(sim: Sim) -> tuple[bytes, bytes, int, float, float]:
        await sim.exs("SP 100000", "HV 2000", "HM", "BG")
        await sim.idle(timeout=60)
        sc = await sim.ex("SC")
        await sim.settle(1.5)  # KI pulls the last counts of friction dead band out
        st = sim.device.state()
        return sc, await sim.ex("TP"), st.tp, st.rp, st.x_m

    return simulate(body, EmulatorConfig(start_m=x0))


@pytest.mark.parametrize("seed", range(4))
def test_homing_from_a_random_start_ends_at_zero_with_sc10(seed: int) -> None:
    x0 = random.Random(seed).uniform(GEOM.reverse_limit_m + 0.01, GEOM.forward_limit_m - 0.01)
    sc, tp_reply, tp, rp, x = _home_from(x0)
    assert sc == b" 10\r\n:"
    assert tp_reply == b" 0\r\n:" and tp == 0 and rp == 0.0
    assert abs(x) < 2 / COUNTS_PER_M  # the sled really sits on index 0 (x = 0)


def test_homing_from_on_the_cam_finds_the_same_index() -> None:
    sc, _, tp, _, x = _home_from(GEOM.home_edge_m - 0.02)  # _HM = 0: stage 1 runs forward
    assert sc == b" 10\r\n:" and tp == 0 and abs(x) < 2 / COUNTS_PER_M


def test_homing_stages_in_order_and_home_input_semantics() -> None:
    async def body(sim: Sim) -> list[str]:
        assert await sim.ex("MG _HMA") == b" 1.0000\r\n:"  # off the cam, pulled up (CN -1)
        await sim.exs("SP 50000", "HV 3000", "HM", "BG")
        seen: list[str] = []
        motion = sim.device.axis.motion
        while sim.device.axis.moving:
            final = "-final" if getattr(motion, "final", None) else ""
            stage = f"stage{getattr(motion, 'stage', '?')}{final}"
            if not seen or seen[-1] != stage:
                seen.append(stage)
            await sim.settle(0.005)
        return seen

    seen = simulate(body, EmulatorConfig(start_m=0.2))
    assert seen == ["stage1", "stage2", "stage3", "stage3-final"]


def test_reversed_home_polarity_runs_away_from_the_cam() -> None:
    """CN n1 = 1 flips _HM, so HM's first stage runs forward -- into the forward limit
    (the coupling motorapp issue #16 warns about, ref §3.5 CN)."""

    async def body(sim: Sim) -> tuple[bytes, bytes]:
        hm = await sim.ex("CN ,1")
        await sim.exs("SP 200000", "HM", "BG")
        await sim.idle(timeout=60)
        return hm, await sim.ex("SC")

    hm, sc = simulate(body, EmulatorConfig(start_m=4.0))
    assert hm == b":" and sc == b" 2\r\n:"


# ---------------------------------------------------------------------------- PT tracking

def test_pt_tracking_of_a_500hz_pa_stream_stays_in_the_ac_dc_sp_envelope() -> None:
    sp, ac, dc = 100_000, 256_000, 256_000  # the thesis's parameters (3.2)
    rng = random.Random(7)

    async def body(sim: Sim) -> tuple[list[tuple[float, float]], float, float]:
        dev = sim.device
        log: list[tuple[float, float]] = []
        original = dev.axis.sample

        def logged() -> None:
            original()
            log.append((dev.axis.rp, dev.axis.rv))

        dev.axis.sample = logged  # type: ignore[method-assign]
        assert await sim.exs(f"SP {sp}", f"AC {ac}", f"DC {dc}", "PT 1") == [b":"] * 4
        t0 = dev.clock.now()
        target = 0.0
        worst_te = 0.0
        for k in range(2500):  # 5 s of PA every 2 ms: a wandering target with jumps
            t = k * 0.002
            target = 60_000 * math.sin(2 * math.pi * 0.4 * t) + (40_000 if k % 700 > 350 else 0)
            target += rng.uniform(-200, 200)
            assert await sim.ex(f"PA {round(target)}") == b":"
            worst_te = max(worst_te, abs(dev.axis.te))
            await dev.clock.sleep_until(t0 + t + 0.002)
        await sim.idle(timeout=10)
        return log, round(target) - dev.axis.rp, worst_te

    log, final_error, worst_te = simulate(body)
    dt = 0.001
    assert len(log) > 4900
    speeds = [v for _, v in log]
    assert max(abs(v) for v in speeds) <= sp + 1e-6
    accels = [(b - a) / dt for a, b in itertools.pairwise(speeds)]
    assert max(abs(a) for a in accels) <= max(ac, dc) * (1 + 1e-9)
    # when speed grows it does so at AC; when it shrinks, at most DC
    for a, (v0, v1) in zip(accels, itertools.pairwise(speeds), strict=False):
        limit = ac if abs(v1) > abs(v0) else dc
        assert abs(a) <= limit * (1 + 1e-9)
    assert final_error == 0.0  # landed exactly on the last target
    assert worst_te < 16384  # the servo followed (no ER trip)


def test_pt_retargets_on_the_fly_and_reverses() -> None:
    async def body(sim: Sim) -> tuple[float, float, float]:
        await sim.exs("PT 1", "SP 100000", "PA 100000")
        await sim.settle(0.5)
        forward = sim.device.axis.rv
        await sim.ex("PA -50000")  # behind: decelerate at DC, reverse, go there
        await sim.settle(0.3)
        reversing = sim.device.axis.rv
        await sim.idle()
        return forward, reversing, sim.device.axis.rp

    forward, reversing, rp = simulate(body)
    assert forward > 0 and reversing < forward and rp == -50000


# ---------------------------------------------------------------------------- limits

def test_forward_limit_switch_decelerates_at_sd_and_blocks_only_that_way() -> None:
    async def body(sim: Sim) -> dict[str, object]:
        dev = sim.device
        await sim.exs("SD 512000", "JG 100000", "BG")
        await sim.until(dev.axis.forward_limit, step=0.001)
        rp_at_switch = dev.axis.rp
        await sim.idle()
        out: dict[str, object] = {"sc": await sim.ex("SC"), "stop_counts": dev.axis.rp - rp_at_switch,
                                  "ts": await sim.ex("TS"), "lf": await sim.ex("MG _LFA"),
                                  "toward": await sim.exs("PR 1000", "BG", "TC1"),
                                  "away": await sim.exs("PR -1000", "BG")}
        return out

    out = simulate(body, EmulatorConfig(start_m=GEOM.forward_limit_m - 0.2))
    assert out["sc"] == b" 2\r\n:"
    assert out["stop_counts"] == pytest.approx(100_000**2 / (2 * 512_000), rel=0.02)
    assert out["ts"] == b" 7\r\n:"  # not moving, motor on, fwd limit active (bit 3 = 0)
    assert out["lf"] == b" 0.0000\r\n:"
    assert out["toward"] == [b":", b"?", b"22 Begin not possible due to Limit Switch\r\n:"]
    assert out["away"] == [b":", b":"]


def test_reverse_limit_with_oe2_turns_the_motor_off() -> None:
    async def body(sim: Sim) -> list[bytes]:
        await sim.exs("OE 2", "JG -50000", "BG")
        await sim.idle()
        return await sim.exs("SC", "MG _MOA")

    assert simulate(body, EmulatorConfig(start_m=GEOM.reverse_limit_m + 0.1)) == [b" 3\r\n:", b" 1.0000\r\n:"]


def test_ld_disables_the_forward_switch() -> None:
    async def body(sim: Sim) -> bytes:
        await sim.exs("LD 1", "PR 20000", "BG")
        await sim.idle()
        return await sim.ex("SC")

    assert simulate(body, EmulatorConfig(start_m=GEOM.forward_limit_m + 0.001)) == b" 1\r\n:"


def test_soft_limits_decelerate_past_fl_and_refuse_beyond() -> None:
    async def body(sim: Sim) -> dict[str, object]:
        dev = sim.device
        await sim.exs("FL 50000", "BL -50000", "SD 1024000", "SP 50000", "PA 200000", "BG")
        await sim.idle()
        return {"sc": await sim.ex("SC"), "rp": dev.axis.rp, "tp": dev.axis.tp,
                "again": await sim.exs("PR 10", "BG", "TC1"), "back": await sim.exs("PA 0", "BG")}

    out = simulate(body)
    assert out["sc"] == b" 2\r\n:"
    assert 50_000 < float(out["rp"]) < 50_000 + 50_000**2 / (2 * 1_024_000) + 200  # type: ignore[arg-type]
    assert out["again"] == [b":", b"?", b"22 Begin not possible due to Limit Switch\r\n:"]
    assert out["back"] == [b":", b":"]


# ---------------------------------------------------------------------------- errors, faults, force

def test_stuck_encoder_trips_er_with_oe1() -> None:
    async def body(sim: Sim) -> list[bytes]:
        await sim.exs("ER 2000", "OE 1", "JG 20000", "BG")
        await sim.settle(0.2)
        sim.device.set_fault("encoder_stuck")
        await sim.until(lambda: not sim.device.axis.motor_on, timeout=5)
        return await sim.exs("SC", "MG _MOA", "TS")

    sc, mo, ts = simulate(body)
    assert sc == b" 8\r\n:" and mo == b" 1.0000\r\n:"
    assert int(ts.split(b"\r")[0]) & 0x60 == 0x60  # error > ER and motor off


def test_amplifier_fault_sets_sc15_and_blocks_bg() -> None:
    async def body(sim: Sim) -> list[bytes]:
        await sim.exs("JG 20000", "BG")
        await sim.settle(0.1)
        sim.device.set_fault("amplifier")
        await sim.settle(0.01)
        return await sim.exs("SC", "MG _MOA", "BG", "TC1")

    assert simulate(body) == [b" 15\r\n:", b" 1.0000\r\n:", b"?", b"20 Begin not valid with motor off\r\n:"]


def test_forced_limit_fault_stops_a_move() -> None:
    async def body(sim: Sim) -> bytes:
        await sim.exs("PR 500000", "BG")
        await sim.settle(0.2)
        sim.device.set_fault("forward_limit")
        await sim.idle()
        return await sim.ex("SC")

    assert simulate(body) == b" 2\r\n:"


def test_an_external_force_deflects_the_servo_like_a_spring() -> None:
    async def body(sim: Sim) -> tuple[float, float]:
        sim.device.push(1000.0)  # KI 0 here: a pure PD spring
        await sim.settle(0.3)
        held = sim.device.state().tp
        await sim.ex("MO")
        await sim.settle(0.3)
        return held, sim.device.state().x_m - 1.0

    held, free = simulate(body, EmulatorConfig(burned=cfg(KI=0)))
    k = 30 * 20 / 65536 * 300 * COUNTS_PER_M  # KP * DAC * force/volt, N/m
    assert held == pytest.approx(1000 / k * COUNTS_PER_M, rel=0.05)  # (Coulomb friction: +-2 %)
    assert free == pytest.approx(0.5 * (1000 - 20) / 150 * 0.3**2, rel=0.15)  # motor off: it just slides


# ---------------------------------------------------------------------------- commands at the wrong time

def test_wrong_time_commands() -> None:
    async def body(sim: Sim) -> dict[str, list[bytes]]:
        out = {"move": await sim.exs("PR 100000", "BG", "BG", "TC1", "MO", "TC1", "PA 5", "TC1", "DC 100000",
                                     "TC1", "JG 5", "TC1", "HM", "TC1")}
        await sim.ex("ST")
        await sim.idle()
        out["jog"] = await sim.exs("JG 10000", "BG", "JG -20000", "MG _JGA", "ST")
        await sim.idle()
        return out

    out = simulate(body)
    assert out["move"] == [b":", b":", b"?", b"21 Begin not valid while running\r\n:",
                           b"?", b"7 Command not valid while running\r\n:",
                           b"?", b"7 Command not valid while running\r\n:",
                           b"?", b"7 Command not valid while running\r\n:",
                           b"?", b"13 JG only valid when running in jog mode\r\n:",
                           b"?", b"7 Command not valid while running\r\n:"]
    assert out["jog"] == [b":", b":", b":", b" 20000.0000\r\n:", b":"]


def test_registers_pa_pr_and_ab() -> None:
    async def body(sim: Sim) -> list[bytes]:
        first = await sim.exs("DP 10000", "PA 8000", "PR ?", "BG")
        await sim.idle()
        await sim.exs("PR 200000", "BG")
        await sim.settle(0.5)
        await sim.ex("AB")
        rp = sim.device.axis.rp
        await sim.settle(0.1)
        assert sim.device.axis.rp == rp  # AB stops the profile at once
        return [*first, await sim.ex("PA ?"), f" {round(rp)}\r\n:".encode(), await sim.ex("SC")]

    r = simulate(body)
    first4, pa, expected_pa, sc = r[:4], r[4], r[5], r[6]
    assert first4 == [b":", b":", b" -2000\r\n:", b":"] and pa == expected_pa and sc == b" 7\r\n:"


def test_find_edge_and_find_index() -> None:
    async def body(sim: Sim) -> list[bytes]:
        await sim.exs("SP 20000", "FE", "BG")
        await sim.idle()
        fe = [await sim.ex("SC"), str(abs(sim.device.state().x_m - GEOM.home_edge_m) < 0.01).encode()]
        await sim.exs("JG 3000", "HV 500", "FI", "BG")
        await sim.idle()
        await sim.settle(1.5)
        return [*fe, await sim.ex("SC"), await sim.ex("TP")]

    assert simulate(body, EmulatorConfig(start_m=0.1)) == [b" 9\r\n:", b"True", b" 10\r\n:", b" 0\r\n:"]


def test_the_same_script_gives_the_same_trace() -> None:
    async def body(sim: Sim) -> list[tuple[int, float]]:
        trace = []
        await sim.exs("PT 1", "PA 30000")
        for k in range(40):
            await sim.ex(f"PA {30000 - 700 * k}")
            await sim.settle(0.002)
            trace.append((sim.device.axis.tp, sim.device.axis.rp))
        return trace

    assert simulate(body) == simulate(body)


def test_with_an_external_plant_the_servo_samples_at_its_own_times() -> None:
    """The plant owns the sled and steps it on its own task; the device samples every TM."""
    import asyncio

    from emulators.galil1816.device import Galil1816
    from emulators.galil1816.sled import Sled
    from wamcell.clock import SimClock, run_sim

    async def main() -> tuple[bytes, int, int, float]:
        clock = SimClock()
        sled = Sled(x0=0.05)

        async def plant() -> None:
            t = clock.now()
            while True:
                t += 0.0005  # the plant's own step
                await clock.sleep_until(t)
                sled.step(0.0005)

        device = Galil1816(clock, EmulatorConfig(burned=cfg(HV=3000)), rail=sled)
        tasks = [asyncio.create_task(plant()), asyncio.create_task(device.run())]
        sim = Sim(device)
        await sim.exs("SP 50000", "HM", "BG")
        await sim.idle(timeout=60)
        sc = await sim.ex("SC")
        await sim.settle(1.5)
        n0 = device.samples
        await sim.settle(1.0)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        return sc, device.state().tp, device.samples - n0, sled.position()

    sc, tp, samples_per_s, x = run_sim(main())
    assert sc == b" 10\r\n:" and tp == 0 and abs(x) < 2 / COUNTS_PER_M
    assert samples_per_s == pytest.approx(1000, abs=1)


def test_tm_sets_the_sample_time_and_speeds_quantise() -> None:
    async def body(sim: Sim) -> tuple[int, list[bytes]]:
        await sim.ex("TM 500")
        n0 = sim.device.samples
        await sim.settle(1.0)
        replies = await sim.exs("SP 25001", "SP ?", "HV 257", "HV ?", "JG -1001", "MG _JGA",
                                "DC 1500", "DC ?")
        return sim.device.samples - n0, replies

    n, replies = simulate(body)
    assert n == pytest.approx(2000, abs=1)
    assert replies == [b":", b" 25000\r\n:", b":", b" 256\r\n:", b":", b" 1000.0000\r\n:",
                       b":", b" 1024\r\n:"]
