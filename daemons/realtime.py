"""``wamcell run --realtime``: the emulated cell and both arm daemons as separate processes.

For each (cell) scenario: start ``python -m emulators.cell_server`` (the plant, both puck
buses on socketcand, both Galils on TCP, all on 127.0.0.1 with ephemeral ports) and wait for
its ready line; write ``left.toml``/``right.toml`` for the two ``python -m daemons.arm``
processes (their CAN and Galil URLs, the joint angles to define, the ring: the left node
listens on a loopback zenoh endpoint, the right one connects); run them to the end of the
task; stop the cell; merge the three MCAP files and report as the simulated runs do, with the
real loop statistics of both daemons.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from daemons import report
from daemons.scenario import Scenario, load
from daemons.summary import check, summarize
from daemons.telemetry import read
from wamcell.errors import LinkTimeout, WamcellError

CELL_MODULE = "emulators.cell_server"
ARM_MODULE = "daemons.arm"
READY_TIMEOUT_S = 120.0
#: the daemons get this long beyond the scenario's own duration (rail homing, start-up), s
EXTRA_S = 180.0
#: a daemon holding for its lost peer this long is stopped (the operator's part), s
HOLD_GRACE_S = 2.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _toml_list(xs: Sequence[object]) -> str:
    return "[" + ", ".join(json.dumps(x) for x in xs) + "]"


def arm_config(side: str, scenario: Scenario, ready: dict[str, Any], out: Path, ring_port: int) -> str:
    """The TOML of one arm daemon for this cell."""
    node = 0 if side == "left" else 1
    endpoint = json.dumps(f"tcp/127.0.0.1:{ring_port}")
    zenoh = f"listen = [{endpoint}]" if side == "left" else f"connect = [{endpoint}]"
    return "\n".join([
        f"side = {json.dumps(side)}",
        f"scenario = {json.dumps(scenario.source)}",
        f"can = {json.dumps(ready['can'][side])}",
        f"galil = {json.dumps(ready['galil'][side])}",
        f"home = {_toml_list(ready['home'][side])}",
        f"telemetry = {json.dumps(str(out / f'{side}.mcap'))}",
        f"candump = {json.dumps(str(out / f'can-{side}.log'))}",
        f"result = {json.dumps(str(out / f'{side}-result.json'))}",
        "probe_window_s = 0.02", f"cycle_timeout_s = {0.9 * scenario.period_s}",
        f"rail_timeout_s = {max(0.02, 10 * scenario.period_s)}", "rail_command_timeout_s = 10.0",
        "[ring]", f"node_id = {node}", f"period_s = {scenario.period_s}", "heartbeat_s = 0.005",
        "[ring.zenoh]", zenoh, "",
    ])


async def _echo(stream: asyncio.StreamReader, prefix: str, sink: Any,
                held: asyncio.Event | None = None) -> None:
    while line := await stream.readline():
        text = line.decode(errors="replace")
        sink.write(f"{prefix}{text}")
        sink.flush()
        if held is not None and "-> SAFE_HOLD" in text:
            held.set()


async def _ready(proc: asyncio.subprocess.Process) -> dict[str, Any]:
    assert proc.stdout is not None
    try:
        async with asyncio.timeout(READY_TIMEOUT_S):
            while line := await proc.stdout.readline():
                if line.startswith(b"READY "):
                    return dict(json.loads(line[6:]))
    except TimeoutError:
        raise LinkTimeout(f"the emulated cell gave no ready line within {READY_TIMEOUT_S} s") from None
    raise WamcellError(f"the emulated cell exited ({await proc.wait()}) before it was ready")


async def _stop(proc: asyncio.subprocess.Process, timeout: float = 30.0) -> int:
    if proc.returncode is None:
        proc.send_signal(signal.SIGTERM)
    try:
        async with asyncio.timeout(timeout):
            return await proc.wait()
    except TimeoutError:
        proc.kill()
        return await proc.wait()


async def _supervise(arms: Sequence[asyncio.subprocess.Process], deadline_s: float,
                     held: asyncio.Event) -> list[int]:
    """Wait for both daemons. Once one exits (its task done, or a fault), or one has been
    holding for its lost peer for ``HOLD_GRACE_S`` (an operator would step in), the daemons
    still running get SIGTERM: a graceful stop. Past ``deadline_s`` too."""
    waits = [asyncio.ensure_future(p.wait()) for p in arms]

    async def held_long() -> None:
        await held.wait()
        await asyncio.sleep(HOLD_GRACE_S)

    watch = asyncio.ensure_future(held_long())
    try:
        await asyncio.wait([*waits, watch], timeout=deadline_s, return_when=asyncio.FIRST_COMPLETED)
    finally:
        watch.cancel()
        for p in arms:
            if p.returncode is None:
                p.send_signal(signal.SIGTERM)
    return [await p.wait() for p in arms]


async def run_cell(scenario: Scenario, out: Path, *, sink: Any = None) -> dict[str, Any]:
    """One scenario in real time; returns its summary (also written to ``out``, which must
    exist)."""
    sink = sink or sys.stdout
    py = sys.executable
    cell = await asyncio.create_subprocess_exec(
        py, "-m", CELL_MODULE, "--scenario", scenario.source, "--truth", str(out / "truth.mcap"),
        "--period", str(max(0.01, scenario.period_s)),
        stdout=asyncio.subprocess.PIPE)
    arms: list[asyncio.subprocess.Process] = []
    echoes: list[asyncio.Task[None]] = []
    held = asyncio.Event()
    try:
        ready = await _ready(cell)
        assert cell.stdout is not None
        echoes.append(asyncio.ensure_future(_echo(cell.stdout, "cell: ", sink)))
        port = _free_port()
        for side in ("left", "right"):
            path = out / f"{side}.toml"
            path.write_text(arm_config(side, scenario, ready, out, port))
            proc = await asyncio.create_subprocess_exec(py, "-m", ARM_MODULE, "--config", str(path),
                                                        stdout=asyncio.subprocess.PIPE,
                                                        stderr=asyncio.subprocess.STDOUT)
            assert proc.stdout is not None
            echoes.append(asyncio.ensure_future(_echo(proc.stdout, f"{side}: ", sink, held)))
            arms.append(proc)
        codes = await _supervise(arms, scenario.duration_s + EXTRA_S, held)
    finally:
        for p in arms:
            await _stop(p)
        await _stop(cell)
        for e in echoes:
            e.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await e
    return _report(scenario, out, codes)


def _report(scenario: Scenario, out: Path, codes: Sequence[int]) -> dict[str, Any]:
    data: dict[str, Any] = {}
    for name in ("left.mcap", "right.mcap", "truth.mcap"):
        if (out / name).exists():
            data.update(read(out / name))
    results = {s: json.loads((out / f"{s}-result.json").read_text())
               for s in ("left", "right") if (out / f"{s}-result.json").exists()}
    completed = len(results) == 2 and all(r["completed"] for r in results.values())
    reason = "; ".join(f"{s}: {r['reason']}" for s, r in results.items() if not r["completed"])
    if len(results) < 2:
        reason = f"daemon exit codes {list(codes)}"
    left = data.get("/left/cycle")
    if left is None:
        raise WamcellError(f"{scenario.name}: the left daemon recorded no cycle ({reason})")
    duration = float(left["t"][-1] - left["t"][0]) if left["t"].size else 0.0
    summary = summarize(data, scenario, completed=completed, duration_s=duration,
                        loops={s: r["loop"] for s, r in results.items()}, reason=reason)
    summary["mode"] = "realtime"
    summary["checks"] = [vars(c) for c in check(summary, scenario)]
    report.write_summary(out / "summary.json", summary)
    report.write_plots(out, data, scenario)
    return summary


def at_period(scenario: Scenario, out: Path, period_s: float) -> Scenario:
    """The scenario run at another control period (a file in ``out`` extending it): a loaded
    machine may not hold 500 Hz in real time. The peer timeout keeps its 10 periods."""
    path = out / "scenario.toml"
    path.write_text(f"extends = {json.dumps(scenario.source)}\nperiod_s = {period_s}\n"
                    f"[timeline]\npeer_timeout_s = {10 * period_s}\n")
    return load(path)


def run_realtime(scenarios: Sequence[Scenario], out: Path, period_s: float | None = None) -> int:
    """``wamcell run --realtime``: every cell scenario in turn; prints each one's loop statistics."""
    ok = True
    for given in scenarios:
        if given.kind != "cell":
            print(f"{given.name}: the planar cell has no devices to run in real time; use --sim")
            continue
        (out / given.name).mkdir(parents=True, exist_ok=True)
        sc = given if period_s is None else at_period(given, out / given.name, period_s)
        summary = asyncio.run(run_cell(sc, out / sc.name))
        for side, loop in summary["loop"].items():
            print(f"{sc.name} {side}: cycles={loop['cycles']} missed={loop['missed']} "
                  f"overruns={loop['overruns']} period_us mean/max={loop['period_mean_us']:.0f}/"
                  f"{loop['period_max_us']:.0f} compute_us mean/max={loop['compute_mean_us']:.0f}/"
                  f"{loop['compute_max_us']:.0f} late_us mean/max={loop['lateness_mean_us']:.0f}/"
                  f"{loop['lateness_max_us']:.0f}")
        print(f"{sc.name}: completed={summary['completed']} {summary['reason']}")
        ok = ok and all(c["ok"] for c in summary["checks"])
    return 0 if ok else 1
