"""Hostile input on the Galil emulator (issue 17, its Galil parts): 32.16 numbers that never
become inf/NaN, errors that never end a connection, a fair and bounded TCP server, loopback
only unless told otherwise, and a control port that refuses non-finite input."""

from __future__ import annotations

import asyncio
import logging
import socket
import statistics
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager

import pytest

from emulators.galil1816.__main__ import main, parse_args
from emulators.galil1816.control import control_command
from emulators.galil1816.device import EmulatorConfig, Galil1816
from tests.galil.conftest import Emu, RawClient
from wamcell.clock import SimClock, run_sim
from wamcell.errors import ConfigError

Served = Callable[..., AbstractAsyncContextManager[Emu]]


async def test_overflow_is_tc6_and_never_ends_the_connection(emulator: Served) -> None:
    async with emulator() as emu:
        c = await emu.client()
        try:
            # today's main: A overflows to inf, B = A-A is NaN, and the MG lines raise out of the
            # interpreter (OverflowError, ValueError) and close the connection
            await c.send(b"A=2147483647;A=A*A*A*A;A=A*A*A*A;A=A*A*A*A;A=A*A*A*A;B=A-A\r")
            await c.expect(b":????:")
            await c.send(b"TC1\r")
            await c.expect(b"6 Number out of range\r\n:")
            await c.send(b"MG A&1;MG @INT[A];MG @FRAC[A];MG @RND[B];TP\r")
            await c.expect(b" 1.0000\r\n: 2147483647.0000\r\n: 0.0000\r\n: 0.0000\r\n: 0\r\n:")
            for sent, want in [(b"A=A+1\r", b"?"), (b"MG A\r", b" 2147483647.0000\r\n:"),
                               (b"m=-2147483648\r", b":"), (b"MG -m\r", b"?"), (b"MG m-1\r", b"?"),
                               (b"MG 2147483648\r", b"?"), (b"MG 1/0\r", b"?"), (b"MG @SQR[-1]\r", b"?"),
                               (b"MG @TAN[90]\r", b"?"), (b"MG 1/3\r", b" 0.3333\r\n:"),
                               (b"MG 1/65536\r", b" 0.0000\r\n:"), (b"MG 1/65536*65536\r", b" 1.0000\r\n:")]:
                assert await c.ask(sent) == want, sent
            assert await c.ask(b"TC1\r") == b"6 Number out of range\r\n:"  # @TAN[90]'s, kept until read
        finally:
            await c.aclose()


async def test_an_internal_error_is_a_question_mark_and_one_log_line(
        emulator: Served, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    async with emulator() as emu:
        c = await emu.client()
        try:
            def boom() -> float:
                raise RuntimeError("a bug")

            monkeypatch.setattr(emu.device.axis, "tv", boom)
            with caplog.at_level(logging.ERROR):
                assert await c.ask(b"TV;TP\r") == b"? 0\r\n:"
            assert await c.ask(b"TC1\r") == b"1 Unrecognized command\r\n:"
            lines = [r.getMessage() for r in caplog.records if "failed inside the emulator" in r.getMessage()]
            assert len(lines) == 1 and "RuntimeError: a bug" in lines[0] and "\n" not in lines[0]
        finally:
            await c.aclose()


async def _tp_delays(b: RawClient, n: int, executed: list[int]) -> tuple[list[float], list[int]]:
    """B's TP round trips (s) and, for each, how many other commands ran meanwhile."""
    delays, others = [], []
    for _ in range(n):
        before = executed[0]
        t0 = time.perf_counter()
        assert await b.ask(b"TP\r") == b" 0\r\n:"
        delays.append(time.perf_counter() - t0)
        others.append(executed[0] - before - 1)
        await asyncio.sleep(0.005)
    return delays, others


async def test_a_pipelining_client_that_never_reads_does_not_stall_another(emulator: Served) -> None:
    async with emulator() as emu:
        device = emu.device
        executed = [0]
        run_command = device.run_command  # every command of every path runs through it

        def counted(text: str) -> object:
            executed[0] += 1
            return run_command(text)

        device.run_command = counted  # type: ignore[assignment,method-assign]
        a, b = await emu.client(), await emu.client()
        try:
            quiet, _ = await _tp_delays(b, 20, executed)
            start = executed[0]
            a.writer.write(b"TP\r" * 300_000)  # 900 kB of commands; a never reads its replies
            busy, others = await _tp_delays(b, 40, executed)
            assert executed[0] - start > 40 * 10  # a's commands really were running meanwhile
            # fairness, independent of the machine's load: b's TP waits for one of a's
            # commands per turn of the event loop its round trip takes (9 turns here, every
            # time), never for a's whole backlog (today's main: 249,164 of a's 300,000 first)
            assert max(others) <= 20, others
            # hence b's TP is delayed by a few commands' time (~30 us each), i.e. a few ms
            assert statistics.median(busy) < statistics.median(quiet) + 0.005, (quiet, busy)
        finally:
            a.writer.transport.abort()
            await b.aclose()


async def test_a_client_whose_replies_pile_up_unread_is_dropped(
        emulator: Served, caplog: pytest.LogCaptureFixture) -> None:
    async with emulator(EmulatorConfig(max_output_bytes=8192)) as emu:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.setblocking(False)
        await asyncio.get_running_loop().sock_connect(sock, ("127.0.0.1", emu.server.port))
        _, writer = await asyncio.open_connection(sock=sock)
        b = await emu.client()
        try:
            with caplog.at_level(logging.WARNING):
                writer.write((b'MG "' + b"x" * 60 + b'";') * 20_000)  # 1.3 MB of replies, never read
                for _ in range(500):  # up to 10 s
                    if emu.server.clients == 1:
                        break
                    await asyncio.sleep(0.02)
            assert emu.server.clients == 1  # a was dropped; b is still there
            assert any("dropping" in r.getMessage() and "unread" in r.getMessage() for r in caplog.records)
            assert await b.ask(b"TP\r") == b" 0\r\n:"
        finally:
            writer.transport.abort()
            await b.aclose()


async def test_connection_limit_and_idle_timeout(emulator: Served, caplog: pytest.LogCaptureFixture) -> None:
    async with emulator(EmulatorConfig(max_clients=2, idle_timeout_s=0.3)) as emu:
        with caplog.at_level(logging.WARNING):
            a, b = await emu.client(), await emu.client()
            assert await a.ask(b"TP\r") == b" 0\r\n:" and await b.ask(b"TP\r") == b" 0\r\n:"
            c = await emu.client()
            assert await asyncio.wait_for(c.reader.read(), 2) == b""  # the third is closed at once
            t0 = time.monotonic()
            for _ in range(8):  # a stays busy (never idle for 0.3 s); b says nothing
                assert await a.ask(b"TP\r") == b" 0\r\n:"
                await asyncio.sleep(0.1)
            assert await asyncio.wait_for(b.reader.read(), 2) == b""  # b was closed for idling
            assert time.monotonic() - t0 < 2
            assert await a.ask(b"TP\r") == b" 0\r\n:"
        messages = [r.getMessage() for r in caplog.records]
        assert any("refusing" in m and "max_clients" in m for m in messages)
        assert any("idle for 0.3 s" in m for m in messages)
        for client in (a, b, c):
            await client.aclose()


async def test_a_client_that_leaves_during_a_trip_point_frees_its_place(emulator: Served) -> None:
    """Found by the socket campaign: each client that sent ``WT 100000`` (or an AM during a jog,
    which waits forever) and disconnected kept its session until the wait ended, so after
    ``max_clients`` of them the emulator refused everyone. The wait now ends with its client."""
    async with emulator(EmulatorConfig(max_clients=2)) as emu:
        for _ in range(4):
            c = await emu.client()
            c.writer.write(b"WT 100000\r")  # 100 s before its ':'
            await c.writer.drain()
            await asyncio.sleep(0.1)
            await c.aclose()
        await asyncio.sleep(1.5)  # > GONE_POLL_S: each wait has looked for its client
        fresh = await emu.client()
        assert await asyncio.wait_for(fresh.ask(b"TP\r"), 5) == b" 0\r\n:"
        await fresh.aclose()


def test_server_limits_are_configurable_and_checked() -> None:
    opts = parse_args(["--listen", "tcp://127.0.0.1:0", "--set", "emulator.max_clients=3",
                       "--set", "emulator.idle_timeout_s=5", "--set", "emulator.max_output_bytes=65536"])
    cfg = opts.config
    assert (cfg.max_clients, cfg.idle_timeout_s, cfg.max_output_bytes) == (3, 5.0, 65536)
    for bad in ("emulator.max_clients=0", "emulator.idle_timeout_s=-1", "emulator.idle_timeout_s=inf"):
        with pytest.raises(ConfigError):
            parse_args(["--listen", "tcp://127.0.0.1:0", "--set", bad])


def test_listen_is_loopback_only_unless_allowed(capsys: pytest.CaptureFixture[str]) -> None:
    for url in ("tcp://0.0.0.0:2323", "tcp://192.168.1.10:23", "tcp://example.com:23"):
        with pytest.raises(ConfigError, match="loopback only"):
            parse_args(["--listen", url])
    assert main(["--listen", "tcp://0.0.0.0:0"]) == 2  # one line, exit 2, nothing bound
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--allow-remote" in err
    assert parse_args(["--listen", "tcp://0.0.0.0:2323", "--allow-remote"]).listen == ("0.0.0.0", 2323)
    for ok in ("tcp://127.0.0.1:0", "tcp://127.0.0.2:0", "tcp://localhost:0", "tcp://[::1]:0"):
        assert parse_args(["--listen", ok]).listen is not None
    # the control port stays on loopback even with --allow-remote
    with pytest.raises(ConfigError, match="loopback only"):
        parse_args(["--listen", "tcp://127.0.0.1:0", "--control", "tcp://0.0.0.0:0", "--allow-remote"])


def test_control_port_refuses_non_finite_and_off_track_input() -> None:
    async def main_() -> list[str]:
        device = Galil1816(SimClock())
        lines = ("place nan", "place inf", "place -inf", "place 1e300", "push nan", "push inf",
                 "place 2.0", "push 10")
        out = [control_command(device, line) for line in lines]
        out.append(control_command(device, "state"))
        return out

    out = run_sim(main_())
    assert all(r.startswith("error:") and "\n" not in r for r in out[:6]), out[:6]
    assert out[6:8] == ["ok", "ok"]
    assert "x_m=2 " in out[8]  # state still works, and the refused inputs changed nothing else
