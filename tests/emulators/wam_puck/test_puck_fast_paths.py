"""The puck emulator's per-frame fast paths give what their plain forms give, bit for bit.

* the safety puck's elbow point (four DH matrices in one array, no identity per sample) against
  the chain of products it replaces, and its speed (the root of a dot) against
  ``np.linalg.norm``;
* the bus's per-group device table against asking every device, across GRPA/B/C changes.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig, FaultConfig, PendantConfig, SafetyConfig
from emulators.wam_puck.safety import SafetyPuck, elbow_point
from wamcell.clock import RealClock
from wamcell.links.memory import MemoryBus
from wamcell.protocols.puck import make_position_reply
from wamcell.protocols.puck.properties import MOTOR
from wamcell.transmission import transmission
from wamcell.wam_data import DH_TABLE


def _plain_elbow_point(q: np.ndarray, along: float) -> np.ndarray:
    """The form the fast path replaced: one 4x4 array per joint, the chain from the identity."""
    t = np.eye(4)
    for row, angle in zip(DH_TABLE[:4], q, strict=True):
        th = angle + row.theta_offset
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(row.alpha), math.sin(row.alpha)
        t = t @ np.array([[ct, -st * ca, st * sa, row.a * ct], [st, ct * ca, -ct * sa, row.a * st],
                          [0.0, sa, ca, row.d], [0.0, 0.0, 0.0, 1.0]])
    result: np.ndarray = t @ np.array([0.0, 0.0, along, 1.0])
    return result[:3]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_elbow_point_is_the_plain_chain() -> None:
    rng = np.random.default_rng(5)
    qs = [rng.uniform(-4.0, 4.0, 4) for _ in range(3000)]
    qs += [np.zeros(4), -np.zeros(4), np.array([math.pi, -math.pi, math.pi / 2, -math.pi / 2]),
           np.array([1e-300, -1e-300, 1e300, 0.0])]
    for q in qs:
        for along in (0.35, 0.0, -0.2, 1e-9):
            assert _same(elbow_point(q, along), _plain_elbow_point(q, along))


class _Ctx:
    """Just what a SafetyPuck asks of its bus; the reading time is set by the test."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def reading_time(self) -> float:
        return self.t

    def call_later(self, delay: float, fn: Callable[[], None]) -> None:
        pass

    def fault(self, kind: str, node: int) -> FaultConfig | None:
        return None


def test_safety_speed_is_the_plain_norm() -> None:
    rng = np.random.default_rng(6)
    ctx = _Ctx()
    cfg = SafetyConfig()
    puck = SafetyPuck(ctx, cfg, PendantConfig(), lambda mode, reason: None, monitor_vers=200)
    p2jp = transmission("wam7w").p2jp[:4, :4]
    counts = rng.integers(-(1 << 20), 1 << 20, 4)
    prev: np.ndarray | None = None
    checked = 0
    for i in range(400):
        counts = counts + rng.integers(-3000, 3000, 4)
        ctx.t = i * 0.002 + float(rng.uniform(0.0, 1e-3))
        for n in (1, 2, 3, 4):
            puck.overhear(make_position_reply(n, int(counts[n - 1])))
        # the overheard counts are 22 bits: the puck unwraps them; these stay inside the range
        p = _plain_elbow_point(p2jp @ counts.astype(np.float64), cfg.elbow_point_m)
        if prev is not None:
            plain = float(np.linalg.norm(p - prev[1]) / (ctx.t - prev[0]))
            assert puck.speed == plain and type(puck.speed) is float
            checked += 1
        prev = (ctx.t, p)  # type: ignore[assignment]
    assert checked == 399


def _plain_members(emu: WamBusEmulator, group: int) -> tuple[object, ...]:
    return tuple(d for d in emu.devices.values() if group in d.groups)


def test_group_table_is_every_devices_groups_across_changes() -> None:
    emu = WamBusEmulator(BusConfig(ft=True, hand=True), MemoryBus("wam").attach("emu"), RealClock())
    grp = {name: MOTOR.id_of(name) for name in ("GRPA", "GRPB", "GRPC")}
    rng = np.random.default_rng(7)
    changed = 0
    for step in range(300):
        for g in range(32):
            assert emu._in_group(g) == _plain_members(emu, g)
            assert emu._targets(g, True) == _plain_members(emu, g)
            assert emu._targets(g, False) == tuple(d for d in emu.devices.values() if d.node == g)
        before = {g: emu._in_group(g) for g in range(8)}
        d = list(emu.devices.values())[int(rng.integers(len(emu.devices)))]
        if step % 50 == 49:
            d.reboot_to_monitor()  # RAM back from EEPROM: the factory groups again
        else:
            d.store[str(rng.choice(list(grp)))] = int(rng.integers(0, 8))
        changed += any(emu._in_group(g) != before[g] for g in range(8))
    assert changed > 100  # memberships did move, and the table followed them
