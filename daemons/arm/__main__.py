"""``wamcell-arm --config left.toml``: one arm's control daemon, in real time.

Composes the puck driver (CAN: ``open_can``), the rail driver (DMC over ``open_stream``), the
controller and a shm_ring node (zenoh, explicit endpoints) around :class:`ArmDaemon`, on a
:class:`~wamcell.clock.RealClock`. Signals: SIGTERM/SIGINT ramp to a safe hold, then idle;
SIGHUP reloads the impedance gains from the scenario file (refused, with the reason logged,
if they do not validate). Logs go to stdout (journald-ready, :mod:`daemons.logs`); systemd is
told READY/STATUS/WATCHDOG/STOPPING (:mod:`daemons.systemd`).

Exit status: 0 when the arm ended idle after a graceful stop, 1 after a fault, 2 for bad
configuration.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import signal
import sys
import time
from collections.abc import AsyncIterator
from dataclasses import asdict, replace
from pathlib import Path

from daemons import logs
from daemons.arm.adapters import DriverPucks
from daemons.arm.config import ArmConfig
from daemons.arm.control import ImpedanceLaw
from daemons.arm.daemon import ArmDaemon, Result
from daemons.arm.estimator import KalmanEstimator
from daemons.arm.ring import make_ring_port
from daemons.puck.config import DriverConfig
from daemons.puck.driver import PuckDriver
from daemons.rail.config import RailConfig
from daemons.rail.driver import RailDriver
from daemons.scenario import Gains, Scenario, load_named
from daemons.states import State
from daemons.systemd import Notifier
from daemons.telemetry import TelemetryWriter
from wamcell.clock import RealClock
from wamcell.config import config_arguments, config_from_args
from wamcell.errors import ConfigError, WamcellError
from wamcell.links.base import CanLink
from wamcell.links.can import open_can
from wamcell.links.candump import CandumpWriter
from wamcell.protocols.frame import CanFrame

log = logging.getLogger("wamcell.arm")


class LoggedLink:
    """A CAN link whose traffic (both directions) also goes to a candump log."""

    def __init__(self, inner: CanLink, writer: CandumpWriter) -> None:
        self.inner, self.writer = inner, writer

    async def send(self, frame: CanFrame) -> None:
        await self.inner.send(frame)
        self.writer.write_nowait(frame)

    async def recv(self, timeout: float | None = None) -> CanFrame:
        frame = await self.inner.recv(timeout)
        self.writer.write_nowait(frame)
        return frame

    async def __aiter__(self) -> AsyncIterator[CanFrame]:
        while True:
            yield await self.recv()

    async def aclose(self) -> None:
        await self.inner.aclose()
        await self.writer.aclose()


def rail_config(cfg: ArmConfig, scenario: Scenario) -> RailConfig:
    r = scenario.rail
    return RailConfig(url=cfg.galil, name=cfg.side, counts_per_m=r.counts_per_m, speed=r.speed,
                      accel=r.accel, decel=r.decel, home_speed=r.home_speed, initial_pa=r.initial_pa,
                      cycle_timeout_s=cfg.rail_timeout_s, command_timeout_s=cfg.rail_command_timeout_s)


def _reload_gains(cfg: ArmConfig) -> Gains:
    return load_named(cfg.scenario).gains


async def run(cfg: ArmConfig) -> Result:
    """Run one arm until its task ends, a fault, or SIGTERM."""
    scenario = load_named(cfg.scenario)
    clock = RealClock(cfg.spin_s)
    link: CanLink = await open_can(cfg.can)
    if cfg.candump:
        link = LoggedLink(link, CandumpWriter(cfg.candump, channel=cfg.side))
    puck_cfg = DriverConfig(probe_window_s=cfg.probe_window_s, cycle_timeout_s=cfg.cycle_timeout_s)
    if cfg.home:
        puck_cfg = replace(puck_cfg, home=cfg.home)
    driver = PuckDriver(link, clock, puck_cfg)
    rail = RailDriver(rail_config(cfg, scenario), clock=clock)
    ring = make_ring_port(cfg.ring, clock, side=cfg.side, peer_side=cfg.peer_side)
    tel = None
    if cfg.telemetry:
        tel = TelemetryWriter(cfg.telemetry, epoch_ns=time.time_ns() - round(clock.now() * 1e9))
    notifier = Notifier()
    daemon = ArmDaemon(scenario, cfg.side, clock=clock, pucks=DriverPucks(driver), rail=rail,
                       ring=ring,
                       law=ImpedanceLaw(scenario, cfg.side), leader=cfg.leader,
                       estimator=KalmanEstimator(scenario), telemetry=tel, notifier=notifier)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, daemon.request_stop)
    loop.add_signal_handler(signal.SIGHUP, daemon.request_reload, lambda: _reload_gains(cfg))
    try:
        await ring.open()
        return await daemon.run()
    finally:
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            loop.remove_signal_handler(sig)
        await ring.aclose()
        await rail.aclose()
        await link.aclose()
        if tel is not None:
            tel.close()
        notifier.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wamcell-arm", description=__doc__.splitlines()[0])
    config_arguments(ap)
    ap.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    logs.setup(logging.DEBUG if args.verbose else logging.INFO)
    try:
        cfg = config_from_args(ArmConfig, args)
    except ConfigError as e:
        print(f"wamcell-arm: {e}", file=sys.stderr)
        return 2
    try:
        result = asyncio.run(run(cfg))
    except ConfigError as e:
        print(f"wamcell-arm: {e}", file=sys.stderr)
        return 2
    except WamcellError as e:
        log.error("%s: %s", cfg.side, e)
        return 1
    if cfg.result:
        out = {**asdict(result), "state": result.state.name}
        Path(cfg.result).write_text(json.dumps(out, indent=2) + "\n")
    return 0 if result.state == State.IDLE else 1


if __name__ == "__main__":
    raise SystemExit(main())
