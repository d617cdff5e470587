"""``wamcell run --realtime``: the emulated cell and both arm daemons as separate processes.

For each scenario, in ``OUT/NAME``:

1. the emulated cell, ``python -m emulators.cell_server --scenario FILE --truth cell.mcap``
   (plant, grasp operator, both puck buses over socketcand, both Galils over TCP, all on
   127.0.0.1 ephemeral ports); its ready line gives the URLs and where each arm rests;
   every child's state reaches the runner as status lines (:mod:`wamcell.protocols.status`),
   never by matching log text;
2. ``left.toml`` and ``right.toml`` written (:func:`arm_config`) and both ``wamcell-arm``
   processes started (``python -m daemons.arm --config ...``): the left one's zenoh ring node
   listens on ``tcp/127.0.0.1:0``, and the right one connects to the port the left reports --
   explicit endpoints, no scouting; the ring is authenticated (issue 17): each node logs in
   with zenoh's user/password authentication and zenoh's access-control list lets it write only
   its own slot (:mod:`shm_ring.keys`, ``ZenohConfig.usrpwd_file``). The credentials are
   ``Options.ring_keys/ring.users`` (``wamcell run --realtime --ring-keys DIR``, made with
   ``wamcell-ring-keys DIR``), else fresh ones generated into ``OUT/NAME/ring-keys/`` (0700,
   the file 0600) for this run only;
3. supervision with a progress line: once one daemon ends, the other is asked for its graceful
   stop (SIGTERM), as the simulated runner does; past the deadline both are; a Ctrl-C stops
   everything in order;
4. the cell stopped, and the same outputs as ``--sim``: telemetry (``left.mcap``,
   ``right.mcap``, ``cell.mcap``, ``can-*.log``), the plots and ``summary.json`` (with the
   daemons' cycle statistics under ``"realtime"``), then the cycle statistics printed: period
   and compute time min/mean/max/stdev, missed release points, overruns, puck and ring
   latencies.

Times in the outputs are seconds from the first control cycle of either arm (the daemons and
the cell share ``time.monotonic`` on one host).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from daemons.telemetry import Arrays, read
from experiments import outcome
from experiments.outcome import Outcome
from experiments.progress import Progress
from wamcell.errors import ConfigError, ProtocolError, WamcellError
from wamcell.procs import Proc, python_module
from wamcell.protocols import status
from wamcell.protocols.status import CellReady
from wamcell.scenario import Scenario, load

SIDES = ("left", "right")
#: allowance for process start-up, rail homing and puck start-up before the task's own time, s
START_ALLOWANCE_S = 90.0
RUN_MARGIN_S = 30.0
#: how long a daemon may take for its graceful stop before it is killed, s
STOP_GRACE_S = 20.0
#: the rail homes at the scenario's top speed here (A.3's 2000 counts/s takes minutes), counts/s
HOME_SPEED = 100_000
HOME_HV = 8_000


@dataclass(frozen=True)
class Options:
    period_s: float = 0.0          #: 0 = the scenario's control period
    #: the daemons' final busy-wait before each release point: none by default here, where
    #: three processes share two cores and a spinning one takes CPU the others need
    spin_s: float = 0.0
    #: > 0: the peer timeout of the scenario's timeline for this run, s (a derived scenario file
    #: is written into the output folder); stalls of a loaded host can exceed the scenarios' 20 ms
    peer_timeout_s: float = 0.0
    #: > 0: the cell and both daemons under SCHED_FIFO at this priority (needs CAP_SYS_NICE;
    #: the kernel's RT throttling still leaves 5 % of each core to everyone else); 0: not;
    #: -1 (the default): :data:`AUTO_RT_PRIORITY` where this user may, else not
    rt_priority: int = -1
    #: CPU placement, ``"cell=1 left=0 right=0"`` (a list like ``0,1`` each); ``"auto"`` (the
    #: default): on a host with 2+ CPUs the cell alone on the last one, both daemons on the
    #: others (:func:`placement`); ``""`` or ``"none"``: no placement. Measured on the quiet
    #: 2-core host (benchmarks/realtime_cell.py --no-sim, 8 runs each, SCHED_FIFO with the
    #: daemons one priority above the cell): unplaced, the cell starved once both arms were
    #: active (plant 16-82 ms behind wall time at worst) and the arms tripped 0.1-0.6 s after
    #: Shift-Activate; placed, the plant stayed within 12-21 ms, the cell's loop-lag p99 was
    #: 0.54-1.14 ms and the arms lasted 1.1-6.0 s (one run reached the cooperative motion), at
    #: the same puck reply p50 (1.1-1.7 ms either way). (An earlier measurement on a host
    #: loaded by other work had favoured no placement.)
    cpus: str = "auto"
    plots: bool = True
    extra: tuple[str, ...] = ()    #: more ``--set`` overrides for both daemons
    #: the ring's credentials folder (``wamcell-ring-keys DIR``: its ``ring.users``, mode 0600);
    #: ``""``: fresh ones generated into the run's output folder (:func:`ring_credentials`)
    ring_keys: str = ""


#: the share of the control period the puck driver waits for a cycle's position replies
PUCK_WAIT_SHARE = 0.75
#: the cell's ground truth is sampled at 250 Hz: a truth record costs ~0.3 ms of the cell's
#: CPU, which it needs for the arms' replies; the contact's dynamics are far slower (~10 Hz)
TRUTH_PERIOD_S = 0.004
#: the SCHED_FIFO priority of ``rt_priority = -1`` where permitted (below the kernel's threaded
#: interrupt handlers at 50)
AUTO_RT_PRIORITY = 10


def fifo_permitted() -> bool:
    """Whether this process may use SCHED_FIFO (tried on itself, then undone)."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, before[0], before[1])
    except OSError:
        return False
    return True


def rt_priority(opts: Options) -> int:
    """The SCHED_FIFO priority the processes get (0: none)."""
    if opts.rt_priority >= 0:
        return opts.rt_priority
    return AUTO_RT_PRIORITY if fifo_permitted() else 0


def cell_priority(arms: int) -> int:
    """The cell's SCHED_FIFO priority beside the daemons' ``arms``: one below, so an arm daemon
    that wakes takes a CPU from the cell at once (the cell is the plant, the daemons are the
    real-time clients; FIFO does not preempt at equal priority)."""
    return max(1, arms - 1) if arms > 0 else 0


def placement(spec: str, cpus: Sequence[int] | None = None) -> dict[str, str]:
    """``{"cell": "1", "left": "0", "right": "0"}`` from ``spec`` (see :attr:`Options.cpus`);
    ConfigError for a malformed one. ``cpus``: the CPUs to place on (default: this process's)."""
    if not spec or spec == "none":
        return {}
    if spec == "auto":
        have = sorted(cpus if cpus is not None else os.sched_getaffinity(0)
                      if hasattr(os, "sched_getaffinity") else [0])
        if len(have) < 2:
            return {}
        arms = ",".join(str(i) for i in have[:-1])
        return {"cell": str(have[-1]), "left": arms, "right": arms}
    out: dict[str, str] = {}
    for item in spec.replace(";", " ").split():
        name, _, value = item.partition("=")
        if name not in ("cell", *SIDES) or not value or not all(c.isdigit() for c in value.split(",")):
            raise ConfigError(f"--cpus {spec!r}: expected e.g. 'cell=1 left=0 right=0'", key="cpus",
                              value=spec, expected="cell=LIST left=LIST right=LIST, LIST like 0 or 0,1")
        out[name] = value
    return out


@dataclass
class Status:
    """What the progress line shows, from the children's status lines."""

    states: dict[str, str] = field(default_factory=lambda: dict.fromkeys(SIDES, "starting"))
    cell: str = ""


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def dump_toml(tables: Mapping[str, Any]) -> str:
    """A TOML document of scalars, arrays and (nested) tables."""
    head = [f"{k} = {_toml(v)}" for k, v in tables.items() if not isinstance(v, Mapping)]
    out = "\n".join(head) + "\n"

    def section(prefix: str, table: Mapping[str, Any]) -> str:
        text = f"\n[{prefix}]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in table.items()
                                           if not isinstance(v, Mapping))
        return text + "".join(section(f"{prefix}.{k}", v) for k, v in table.items() if isinstance(v, Mapping))
    return out + "".join(section(k, v) for k, v in tables.items() if isinstance(v, Mapping))


def scenario_file(scenario: Scenario, out: Path, opts: Options) -> Path:
    """The scenario file the processes read: the scenario's own, or one derived from it in
    ``out`` (``extends`` it, overriding what ``opts`` asks for)."""
    source = Path(scenario.source).resolve()
    if not opts.peer_timeout_s:
        return source
    path = out / "scenario.toml"
    path.write_text(f"# {scenario.name} for a real-time run on this host\n" + dump_toml(
        {"extends": str(source), "timeline": {"peer_timeout_s": opts.peer_timeout_s}}))
    return path


def arm_config(side: str, scenario: Scenario, cell: CellReady, out: Path, *,
               ring: Mapping[str, Any], period_s: float = 0.0, spin_s: float = 0.0,
               rt_priority: int = 0, cpus: str = "") -> dict[str, Any]:
    """The daemon config of ``side`` against the emulated cell whose ready line is ``cell``."""
    return {
        "side": side, "scenario": str(Path(scenario.source).resolve()),
        "can": {"url": cell.can[side]},
        # enumeration over socketcand through a busy emulator takes more than the 1 ms of a bus;
        # a cycle's replies may take 3/4 of its period (the driver's 1.5 ms is 3/4 of 2 ms)
        "pucks": {"home": [float(x) for x in cell.home[side]], "probe_window_s": 0.02,
                  "cycle_timeout_s": round(PUCK_WAIT_SHARE * (period_s or scenario.period_s), 6)},
        "rail": {"url": cell.galil[side], "home_speed": HOME_SPEED, "home_hv": HOME_HV},
        "ring": {"node_id": SIDES.index(side), "name": "rt",
                 **{k: v for k, v in ring.items() if k != "zenoh"}, "zenoh": ring.get("zenoh", {})},
        "telemetry": {"mcap": str(out / f"{side}.mcap"), "candump": str(out / f"can-{side}.log"),
                      "result": str(out / f"{side}.json")},
        "loop": {"period_s": period_s, "spin_s": spin_s, "rt_priority": rt_priority,
                 "cpus": [int(c) for c in cpus.split(",") if c]},
    }


def ready_of(line: str) -> CellReady | None:
    """The cell server's ready line (:class:`wamcell.protocols.status.CellReady`), if ``line``
    is one; a ready line without both arms is a ``ProtocolError``."""
    msg = status.decode(line)
    if not isinstance(msg, CellReady):
        return None
    if not all(isinstance(m, dict) and set(m) >= set(SIDES) for m in (msg.can, msg.galil, msg.home)):
        raise ProtocolError(f"emulated cell: ready line without can/galil/home of both arms: {line!r}")
    return msg


def endpoint_of(line: str) -> str | None:
    """The ring endpoint an arm daemon's status line reports, if ``line`` is one."""
    msg = status.decode(line)
    return msg.endpoint if isinstance(msg, status.RingEndpoint) else None


def ring_credentials(out: Path, keys_dir: str = "") -> Path:
    """The user/password dictionary both daemons' ring nodes use (``ZenohConfig.usrpwd_file``):
    ``keys_dir/ring.users`` if given (checked: a regular file, mode 0600 or tighter), else a
    fresh one for nodes 0 and 1 in ``out/ring-keys/`` (folder 0700, file 0600). ``ConfigError``
    for a missing or loose file."""
    from shm_ring import keys

    if keys_dir:
        return keys.check_secret(Path(keys_dir) / keys.USERS, "--ring-keys")
    folder = out / "ring-keys"
    folder.mkdir(mode=0o700, exist_ok=True)
    os.chmod(folder, 0o700)
    return keys.write_users(folder, [SIDES.index(s) for s in SIDES])


class RealtimeRun:
    """One scenario in real time (see module doc)."""

    def __init__(self, scenario: Scenario, out: Path, opts: Options) -> None:
        self.scenario, self.out, self.opts = scenario, out, opts
        self.progress = Progress(scenario.name)
        self.status = Status()
        self.loop_t0 = 0.0
        source = str(scenario_file(scenario, out, opts))
        self.scenario = load(source)
        self.rt_priority = rt_priority(opts)
        self.cpus = placement(opts.cpus)
        self.cell = Proc("cell", python_module(
            "emulators.cell_server", "--scenario", source, "--truth", str(out / "cell.mcap"),
            "--period", str(TRUTH_PERIOD_S), "--rt-priority", str(cell_priority(self.rt_priority)),
            "--stats", str(out / "cell-stats.json"),
            *(["--cpus", self.cpus["cell"]] if "cell" in self.cpus else [])),
                         log=out / "cell.log", on_line=self._line)
        self.arms = {s: Proc(s, python_module("daemons.arm", "--config", str(out / f"{s}.toml"),
                                              *opts.extra),
                             log=out / f"{s}.log", on_line=self._line) for s in SIDES}

    def _line(self, name: str, line: str) -> None:
        try:
            msg = status.decode(line)
        except ProtocolError as e:
            msg = None
            self.progress.note(f"  [{name}] {e}")
        if isinstance(msg, status.CellStatus):
            grasped = ",".join(msg.grasped) or "none"
            self.status.cell = f"grasped={grasped} contact={msg.contact_N:.1f}N"
        elif isinstance(msg, status.ArmStatus) and msg.side in self.status.states:
            self.status.states[msg.side] = msg.state
        elif msg is None and (" WARNING " in line or " ERROR " in line):  # a child's log line
            self.progress.note(f"  [{name}] {line}")
        if isinstance(msg, status.CellStatus | status.ArmStatus):
            loop = asyncio.get_running_loop()
            states = " ".join(f"{s}={self.status.states[s]:<12}" for s in SIDES)
            self.progress.show(loop.time() - self.loop_t0, f"{states} {self.status.cell}")

    async def run(self) -> dict[str, dict[str, Any]]:
        """Run the processes; the daemons' result files by side."""
        self.loop_t0 = asyncio.get_running_loop().time()
        await self.cell.start()
        try:
            cell = await self.cell.wait_for(ready_of, 120.0, what="ready line")
            await self._start_arms(cell)
            await self._supervise()
        finally:
            for arm in self.arms.values():
                await arm.stop(STOP_GRACE_S)
            await self.cell.stop(10.0)
        states = " ".join(f"{s}={self.status.states[s]}" for s in SIDES)
        self.progress.show(asyncio.get_running_loop().time() - self.loop_t0, states, final=True)
        results = {}
        for side in SIDES:
            path = self.out / f"{side}.json"
            results[side] = json.loads(path.read_text()) if path.exists() else {
                "side": side, "exit": self.arms[side].returncode, "completed": False,
                "reason": f"no result file (exit {self.arms[side].returncode})", "loop": {}}
        return results

    async def _start_arms(self, cell: CellReady) -> None:
        sc, out = self.scenario, self.out
        period = self.opts.period_s
        auth = {"usrpwd_file": str(ring_credentials(out, self.opts.ring_keys).resolve())}
        (out / "left.toml").write_text(dump_toml(arm_config(
            "left", sc, cell, out, ring={"zenoh": {"listen": ["tcp/127.0.0.1:0"], **auth}}, period_s=period,
            spin_s=self.opts.spin_s, rt_priority=self.rt_priority, cpus=self.cpus.get("left", ""))))
        left = self.arms["left"]
        await left.start()
        endpoint = await left.wait_for(endpoint_of, 120.0, what="ring endpoint line")
        (out / "right.toml").write_text(dump_toml(arm_config(
            "right", sc, cell, out, ring={"zenoh": {"connect": [endpoint], **auth}}, period_s=period,
            spin_s=self.opts.spin_s, rt_priority=self.rt_priority, cpus=self.cpus.get("right", ""))))
        await self.arms["right"].start()

    async def _supervise(self) -> None:
        deadline = START_ALLOWANCE_S + self.scenario.duration_s + RUN_MARGIN_S
        waits = {asyncio.ensure_future(p.wait()): side for side, p in self.arms.items()}
        try:
            _, pending = await asyncio.wait(waits, timeout=deadline, return_when=asyncio.FIRST_COMPLETED)
            for arm in self.arms.values():  # one ended (or the deadline): the other stops gracefully
                arm.send(signal.SIGTERM)
            if pending:
                await asyncio.wait(pending, timeout=STOP_GRACE_S)
        finally:
            for w in waits:
                w.cancel()
            await asyncio.gather(*waits, return_exceptions=True)


def merge(out: Path) -> dict[str, Arrays]:
    """Telemetry of the three processes as one ``{topic: {field: array}}``, times shifted so
    that 0 is the first control cycle of either arm (truth before it dropped)."""
    data: dict[str, Arrays] = {}
    for name in ("left.mcap", "right.mcap", "cell.mcap"):
        if (out / name).exists():
            with contextlib.suppress(WamcellError, ValueError, OSError):
                data.update(read(out / name))
    firsts = [data[t]["t"][0] for t in ("/left/cycle", "/right/cycle") if t in data and data[t]["t"].size]
    t0 = min(firsts) if firsts else 0.0
    for topic, arrays in data.items():
        keep = arrays["t"] >= t0
        data[topic] = {k: (v[keep] if v.shape[:1] == keep.shape else v) for k, v in arrays.items()}
        data[topic]["t"] = data[topic]["t"] - t0
    return data


def cycle_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The daemons' cycle statistics, one row per figure, µs unless said."""
    rows: list[tuple[str, ...]] = [("", *SIDES)]

    def val(side: str, *path: str) -> str:
        v: Any = results[side]
        for p in path:
            v = v.get(p) if isinstance(v, Mapping) else None
        return "-" if v is None else (f"{v:.0f}" if isinstance(v, float) else str(v))

    rows += [("exit", *(val(s, "exit") for s in SIDES)),
             ("completed", *(val(s, "completed") for s in SIDES)),
             ("rate (Hz)", *(val(s, "loop", "rate_hz") for s in SIDES)),
             ("cycles", *(val(s, "loop", "cycles") for s in SIDES)),
             ("missed release points", *(val(s, "loop", "missed") for s in SIDES)),
             ("overruns", *(val(s, "loop", "overruns") for s in SIDES)),
             ("process CPU (fraction of a core)", *(f"{results[s].get('cpu', 0):.2f}" for s in SIDES))]
    for what in ("period", "compute", "lateness"):
        for stat in ("min", "mean", "max", "stdev"):
            rows.append((f"{what} {stat}", *(val(s, "loop", f"{what}_{stat}_us") for s in SIDES)))
    rows += [("puck reply latency p50", *(val(s, "pucks", "latency_p50_us") for s in SIDES)),
             ("puck reply latency p99", *(val(s, "pucks", "latency_p99_us") for s in SIDES)),
             ("puck cycles missing replies", *(val(s, "pucks", "missed_cycles") for s in SIDES)),
             ("rail replies late (ridden through)", *(val(s, "rail", "late") for s in SIDES)),
             ("ring latency mean", *(val(s, "ring", "latency_us", "mean") for s in SIDES)),
             ("ring latency max", *(val(s, "ring", "latency_us", "max") for s in SIDES))]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows)


def finish(scenario: Scenario, out: Path, results: Mapping[str, Mapping[str, Any]], *,
           others: dict[str, dict[str, Any]], plots: bool) -> Outcome:
    """summary.json and the plots of one real-time run, as the simulated runner writes them
    (:func:`experiments.outcome.finish`), with the daemons' results under ``"realtime"``."""
    reason = "; ".join(f"{s}: {results[s].get('reason', '')}" for s in SIDES
                       if not results[s].get("completed"))
    return outcome.finish(
        scenario, out, merge(out), completed=all(bool(results[s].get("completed")) for s in SIDES),
        reason=reason, loops={s: dict(results[s].get("loop", {})) for s in SIDES}, others=others,
        plots=plots, extra={"mode": "realtime", "realtime": {s: dict(results[s]) for s in SIDES}})


async def _run_all(scenarios: Sequence[Scenario], out: Path, opts: Options) -> list[Outcome]:
    outcomes: list[Outcome] = []
    done: dict[str, dict[str, Any]] = {}
    for sc in scenarios:
        if sc.kind != "cell":
            print(f"{sc.name}: a {sc.kind} scenario has no cell to run in real time; use --sim")
            continue
        where = out / sc.name
        where.mkdir(parents=True, exist_ok=True)
        run = RealtimeRun(sc, where, opts)
        task = asyncio.ensure_future(run.run())
        loop = asyncio.get_running_loop()
        loop.add_signal_handler(signal.SIGINT, task.cancel)
        loop.add_signal_handler(signal.SIGTERM, task.cancel)
        try:
            results = await task
        finally:
            loop.remove_signal_handler(signal.SIGINT)
            loop.remove_signal_handler(signal.SIGTERM)
        o = finish(run.scenario, where, results, others=done, plots=opts.plots)
        print(f"\n{sc.name}: cycle statistics of the arm daemons (µs)\n{cycle_table(results)}\n")
        done[sc.name] = o.summary
        outcomes.append(o)
    return outcomes


def run_realtime(scenarios: Sequence[Scenario], out: Path, opts: Options | None = None) -> int:
    """Run ``scenarios`` one after the other in real time; 0 if every check passed."""
    opts = opts or Options()
    try:
        outcomes = asyncio.run(_run_all(scenarios, out, opts))
    except asyncio.CancelledError:
        print("wamcell run --realtime: interrupted", file=sys.stderr)
        return 130
    except WamcellError as e:
        print(f"wamcell run --realtime: {e}", file=sys.stderr)
        return 2
    if not outcomes:
        return 2
    return 0 if outcome.conclude(outcomes, out, plots=opts.plots) else 1

