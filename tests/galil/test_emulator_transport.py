"""Transports and faults: several TCP clients, disconnect/refuse/mute/slow faults, the pty
with EO echo, in-memory streams on simulated time, the control port and the config file."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path

import pytest

from emulators.galil1816.config import load_config
from emulators.galil1816.control import control_command
from emulators.galil1816.device import EmulatorConfig, Faults, Galil1816
from emulators.galil1816.transport import PtyPort, serve
from tests.galil.conftest import Emu
from wamcell.clock import RealClock, SimClock, run_sim
from wamcell.errors import ConfigError, LinkClosed
from wamcell.links.memory import memory_stream_pair
from wamcell.links.stream import open_stream

Served = Callable[..., AbstractAsyncContextManager[Emu]]


async def test_two_clients_share_one_controller(emulator: Served) -> None:
    async with emulator() as emu:
        a, b = await emu.client(), await emu.client()
        try:
            assert await a.ask(b"DP 777\r") == b":"
            assert await b.ask(b"TP\r") == b" 777\r\n:"
            await a.send(b"TP;")  # a half line from a...
            assert await b.ask(b"MG 1\r") == b" 1.0000\r\n:"  # ...does not disturb b
            await a.send(b"TE\r")
            await a.expect(b" 777\r\n: 0\r\n:")
            assert emu.server.clients == 2
        finally:
            await a.aclose()
            await b.aclose()


async def test_disconnect_and_refuse_faults(emulator: Served) -> None:
    async with emulator() as emu:
        a, b = await emu.client(), await emu.client()
        try:
            emu.device.disconnect_all()
            for c in (a, b):
                assert await asyncio.wait_for(c.reader.read(), 2) == b""  # EOF: dropped
            emu.device.set_fault("refuse_connections")
            c = await emu.client()
            assert await asyncio.wait_for(c.reader.read(), 2) == b""
            await c.aclose()
            emu.device.set_fault("refuse_connections", False)
            d = await emu.client()
            assert await d.ask(b"\r") == b":"
            await d.aclose()
        finally:
            await a.aclose()
            await b.aclose()


async def test_mute_and_slow_reply_faults(emulator: Served) -> None:
    async with emulator() as emu:
        c = await emu.client()
        try:
            emu.device.set_fault("mute")
            await c.send(b"DP 5\r")
            with pytest.raises(TimeoutError):
                await asyncio.wait_for(c.reader.read(1), 0.2)
            emu.device.set_fault("mute", False)
            assert await c.ask(b"TP\r") == b" 5\r\n:"  # the muted command still ran
            emu.device.set_fault("slow_reply_s", 0.15)
            loop = asyncio.get_running_loop()
            t0 = loop.time()
            assert await c.ask(b"TP\r") == b" 5\r\n:"
            assert loop.time() - t0 >= 0.15
        finally:
            await c.aclose()


async def test_overlong_line_is_refused_with_tc5(emulator: Served) -> None:
    async with emulator() as emu:
        c = await emu.client()
        try:
            await c.send(b"MG " + b"1+" * 60 + b"1\r")
            await c.expect(b"?")
            assert await c.ask(b"TC1\r") == b"5 Input buffer full\r\n:"
        finally:
            await c.aclose()


async def test_pty_echoes_with_eo1_only(tmp_path: Path) -> None:
    device = Galil1816(RealClock(spin_s=0.0))
    port = PtyPort(device, str(tmp_path / "galilpci0"))
    await port.start()
    host = await open_stream(str(tmp_path / "galilpci0"))
    try:
        async def reply(n: int) -> bytes:
            data = b""
            while len(data) < n:
                data += await host.read(n - len(data), timeout=2)
            return data

        await host.write(b"TPA\r")
        assert await reply(9) == b"TPA\r 0\r\n:"  # echo first (CR included), then the reply
        await host.write(b"EO0\r")
        assert await reply(5) == b"EO0\r:"  # the echo precedes the command taking effect
        await host.write(b"TPA\r")
        assert await reply(5) == b" 0\r\n:"
    finally:
        await host.aclose()
        await port.aclose()
    assert not (tmp_path / "galilpci0").exists()


def test_serve_over_a_memory_stream_on_simulated_time() -> None:
    async def main() -> bytes:
        device = Galil1816(SimClock())
        host, dev_end = memory_stream_pair("galil")
        task = asyncio.create_task(serve(device, dev_end))
        await host.write(b"PR 2500;BG;AM;TP\r")
        data = b""
        while not data.endswith(b"\r\n:"):
            data += await host.read(timeout=10)
        await host.aclose()
        await task
        with pytest.raises(LinkClosed):
            await dev_end.read()
        return data

    data = run_sim(main())
    assert data.startswith(b":::") and abs(int(data[3:-3]) - 2500) < 100


def test_control_commands() -> None:
    async def main() -> list[str]:
        device = Galil1816(SimClock())
        out = [control_command(device, line) for line in
               ("fault amplifier on", "fault slow_reply_s 0.5", "fault nope", "fault slow_reply_s -1",
                "push 100", "place 2.0", "frobnicate", "help")]
        out.append(control_command(device, "state"))
        return out

    out = run_sim(main())
    assert out[:2] == ["ok", "ok"]
    assert out[2].startswith("error: unknown fault") and out[3].startswith("error:")
    assert out[4:6] == ["ok", "ok"] and out[6].startswith("error: bad command")
    assert out[7].startswith("commands")
    assert "x_m=2 " in out[8] and "faults=amplifier,slow_reply_s" in out[8]


def test_config_file_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "emu.toml"
    path.write_text('[emulator]\nstart_m = 0.5\nrevision = "DMC1816 Rev 9.9z"\n[burned]\nSP = 100000\n'
                    "[sled]\nmass_kg = 200\n[faults]\nslow_reply_s = 0.01\n")
    cfg = load_config(str(path), ["faults.amplifier=true", "track.index_pitch=4000"])
    assert cfg.start_m == 0.5 and cfg.revision.endswith("9.9z") and cfg.burned["SP"] == 100000
    assert cfg.sled.mass_kg == 200.0 and cfg.geometry.index_pitch == 4000
    assert cfg.faults == Faults(amplifier=True, slow_reply_s=0.01)


@pytest.mark.parametrize(
    ("text", "key"),
    [("[emulator]\nstart = 1\n", "emulator.start"), ("[burned]\nQQ = 1\n", "burned.QQ"),
     ("[sled]\nmass_kg = 'heavy'\n", "sled.mass_kg"), ("[bogus]\n", "bogus"),
     ("[track]\nindex_pitch = 1.5\n", "track.index_pitch")],
)
def test_config_errors_name_file_and_key(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(str(path))
    assert info.value.key == key and str(path) in str(info.value)


def test_config_rejects_unknown_burned_settings_in_code() -> None:
    with pytest.raises(ConfigError):
        EmulatorConfig(burned={"XX": 1.0})
