"""The rail driver against the emulator: in memory on simulated time, and over TCP and a pty."""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import TypeVar

import pytest

from daemons.rail import RailConfig, RailDriver
from emulators.galil1816.device import EmulatorConfig, Galil1816
from emulators.galil1816.transport import PtyPort, TcpServer
from tests.daemons.rail.conftest import MemoryLink
from wamcell.clock import RealClock, SimClock, run_sim
from wamcell.errors import (
    ConfigError,
    ControlError,
    DeviceError,
    LinkClosed,
    LinkError,
    LinkTimeout,
    ProtocolError,
)

T = TypeVar("T")
FAST_HOME = {"home_speed": 100_000, "home_hv": 4000}


def on_sim(body: Callable[[RailDriver, Galil1816, MemoryLink], Awaitable[T]], *,
           emu: EmulatorConfig | None = None, **rail: object) -> T:
    async def main() -> T:
        device = Galil1816(SimClock(), emu)
        servo = asyncio.create_task(device.run())
        link = MemoryLink(device)
        driver = RailDriver(RailConfig(url="memory://", serial=False, **rail), clock=SimClock(),  # type: ignore[arg-type]
                            opener=link.open)
        try:
            return await body(driver, device, link)
        finally:
            await driver.aclose()
            await link.aclose()
            servo.cancel()
            await asyncio.gather(servo, return_exceptions=True)

    return run_sim(main())


@pytest.mark.parametrize("start_m", [0.05, 1.3, 3.9])
def test_start_homes_and_moves_to_the_initial_position(start_m: float) -> None:
    Result = tuple[str, int, int, bool, int]

    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> Result:
        await driver.start()
        await asyncio.sleep(1.0)
        st = device.state()
        return driver.revision, st.tp, round(st.rp), st.pt, await driver.cycle(314500)

    rev, tp, rp, pt, cycle_tp = on_sim(body, emu=EmulatorConfig(start_m=start_m), **FAST_HOME)
    assert rev == "DMC1816 Rev 1.1a"
    assert rp == 314500 and abs(tp - 314500) <= 2 and pt and abs(cycle_tp - 314500) <= 2


def test_thesis_homing_speed_is_sp_2000() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> tuple[float, float]:
        await driver.connect()
        task = asyncio.create_task(driver.initialise())
        await asyncio.sleep(0.5)
        speeds = (device.axis.settings["SP"], abs(device.axis.rv))
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return speeds

    sp, rv = on_sim(body, emu=EmulatorConfig(start_m=0.1))
    assert sp == 2000 and rv == pytest.approx(2000)


def test_a_500hz_cycle_stream_tracks_in_pt_mode() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> tuple[list[int], float]:
        await driver.start()
        seen = []
        t0 = driver.clock.now()
        for k in range(500):  # 1 s at 500 Hz: a 20 mm ramp
            seen.append(await driver.cycle(314500 + 7 * k))
            await driver.clock.sleep_until(t0 + (k + 1) * 0.002)
        await driver.wait_motion_done(5.0)
        return seen, device.axis.rp

    seen, rp = on_sim(body, emu=EmulatorConfig(start_m=0.05), **FAST_HOME)
    assert rp == 314500 + 7 * 499
    assert seen[-1] > seen[0] + 3000 and all(b >= a - 5 for a, b in itertools.pairwise(seen))


def test_exchange_works_in_metres() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> float:
        await driver.start()
        await asyncio.sleep(1.5)  # settle
        return await driver.exchange(314500 / 167954)

    metres = on_sim(body, emu=EmulatorConfig(start_m=0.05), **FAST_HOME)
    assert metres == pytest.approx(314500 / 167954, abs=2e-5)


def test_refused_pa_raises_device_error_with_tc_text_and_stops() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> tuple[DeviceError, bool]:
        await driver.connect()
        await driver.command("MO")
        with pytest.raises(DeviceError) as info:
            await driver.cycle(1000)
        return info.value, driver.tracking

    err, tracking = on_sim(body)
    assert err.code == 20 and err.text == "Begin not valid with motor off" and not tracking


def test_bad_targets_are_typed_errors() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> None:
        await driver.connect()
        with pytest.raises(ControlError):
            await driver.exchange(math.nan)
        with pytest.raises(ProtocolError):
            await driver.cycle(2**31)

    on_sim(body)


def test_timeouts_discard_late_replies_and_reconnect_after_three() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> tuple[int, int, int, int]:
        await driver.connect()
        await driver.command("PT 1")
        driver.tracking = True
        device.set_fault("slow_reply_s", 0.05)  # > cycle_timeout_s: one timeout ...
        with pytest.raises(LinkTimeout):
            await driver.cycle(0)
        device.set_fault("slow_reply_s", 0.0)
        await asyncio.sleep(0.2)  # ... whose late reply arrives now
        await driver.command("DP 1234")
        first = await driver.cycle(1234)  # reads its own reply, not the late one
        device.set_fault("mute")
        # the controller answers again by the time the driver reconnects (after timeout 3)
        loop = asyncio.get_running_loop()
        loop.call_later(2.5 * driver.config.cycle_timeout_s, device.set_fault, "mute", False)
        for _ in range(3):
            with pytest.raises(LinkTimeout):
                await driver.cycle(1234)
        after = await driver.cycle(1234)
        return first, link.opened, driver.reconnects, after

    first, opened, reconnects, after = on_sim(body)
    assert first == 1234 and opened == 2 and reconnects == 1 and after == 1234


def test_a_dropped_link_reconnects_and_tracking_resumes() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> tuple[int, bool, int]:
        await driver.connect()
        await driver.cycle(0)
        device.disconnect_all()
        await asyncio.sleep(0)
        with pytest.raises(LinkClosed):
            await driver.cycle(500)
        back = await driver.cycle(500)  # PT 1 again (the reconnect stopped the sled), then PA
        await asyncio.sleep(1.0)
        return link.opened, device.axis.pt, back

    opened, pt, _ = on_sim(body)
    assert opened == 2 and pt


def test_reconnect_gives_up_with_link_error() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> None:
        await driver.connect()
        link.refuse = True
        device.disconnect_all()
        await asyncio.sleep(0)
        with pytest.raises(LinkError, match="cannot reconnect"):
            await driver.cycle(0)

    on_sim(body, reconnect_delay_s=0.01)


def test_wrong_model_is_refused() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> None:
        with pytest.raises(DeviceError, match="DMC4143"):
            await driver.connect()

    on_sim(body, expect_model="DMC4143")


def test_homing_failure_reports_the_stop_code() -> None:
    async def body(driver: RailDriver, device: Galil1816, link: MemoryLink) -> DeviceError:
        await driver.connect()
        await driver.command("CN ,1")  # reversed home polarity: HM runs into the forward limit
        with pytest.raises(DeviceError) as info:
            await driver.initialise()
        return info.value

    err = on_sim(body, emu=EmulatorConfig(start_m=4.0), **FAST_HOME)
    assert err.code == 2 and "forward limit" in err.text


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"cycle_timeout_s": 0}, "rail.cycle_timeout_s"), ({"max_timeouts": 0}, "rail.max_timeouts"),
     ({"counts_per_m": -1.0}, "rail.counts_per_m")],
)
def test_config_errors(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(ConfigError) as info:
        RailConfig(**kwargs)  # type: ignore[arg-type]
    assert info.value.key == key


def test_serial_is_inferred_from_the_url() -> None:
    assert RailConfig(url="tcp://127.0.0.1:23").serial is False
    assert RailConfig(url="/dev/galilpci0").serial is True


async def test_over_tcp_in_real_time() -> None:
    device = Galil1816(RealClock(spin_s=0.0))
    servo = asyncio.create_task(device.run())
    server = TcpServer(device)
    await server.start()
    driver = RailDriver(RailConfig(url=server.url, cycle_timeout_s=0.5))
    try:
        assert await driver.connect() == "DMC1816 Rev 1.1a"
        await driver.command("DP 42")
        assert await driver.cycle(42) == 42
        assert await driver.number("PA ?") == 42  # the PT move to 42 has ended there
    finally:
        await driver.aclose()
        await server.aclose()
        servo.cancel()
        await asyncio.gather(servo, return_exceptions=True)


async def test_over_a_pty_with_echo(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    device = Galil1816(RealClock(spin_s=0.0))
    servo = asyncio.create_task(device.run())
    port = PtyPort(device, str(tmp_path / "galilpci0"))
    await port.start()
    driver = RailDriver(RailConfig(url=str(tmp_path / "galilpci0"), cycle_timeout_s=0.5))
    try:
        with caplog.at_level(logging.INFO):
            await driver.connect()  # EO0 first; its echo is skipped
        assert device.interpreter.g.eo == 0
        await driver.command("DP 77")
        assert await driver.cycle(77) == 77
    finally:
        await driver.aclose()
        await port.aclose()
        servo.cancel()
        await asyncio.gather(servo, return_exceptions=True)


def test_the_memoised_cycle_line_is_the_codecs_line() -> None:
    """``TPX;PA n`` comes from a memo by target: the commands and bytes the plain form built."""
    import random

    from daemons.rail.driver import TELL_POSITION, _cycle_line, _set
    from wamcell.protocols.galil import encode_line

    rng = random.Random(5)
    targets = [0, 1, -1, 314500, -2**31, 2**31 - 1] + [rng.randint(-2**31, 2**31 - 1) for _ in range(500)]
    for target in targets + targets:  # the second pass from the memo
        commands, line = _cycle_line(target)
        plain = [TELL_POSITION, _set("PA", target)]
        assert list(commands) == plain and line == encode_line(plain, xyzw=True)
    assert _cycle_line(314500)[1] == b"TPX;PA 314500\r"


def test_the_memoised_position_is_the_parsed_reply() -> None:
    """A ``TPX`` reply's count comes from a memo by text: the plain parse's, and a text that
    does not parse raises every time."""
    from daemons.rail.driver import _position
    from wamcell.protocols.galil import parse_numbers

    texts = [" 0", " -0", "0000314500", " -2147483648", " 2147483647", " 12.5", "-0012", " 7, 8", " 1e3"]
    for text in texts + texts:  # the second pass from the memo
        try:
            want: int | str = int(parse_numbers(text)[0])
        except ProtocolError as exc:
            want = str(exc)
        try:
            got: int | str = _position(text)
        except ProtocolError as exc:
            got = str(exc)
        assert got == want and type(got) is type(want), text
    for _ in range(2):
        for bad in ("", " ", "abc", " 1 2x"):
            with pytest.raises(ProtocolError):
                _position(bad)
    assert _position(" -0") == 0 and _position("0000314500") == 314500
