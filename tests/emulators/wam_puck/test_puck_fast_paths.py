"""The puck emulator's per-frame fast paths give what their plain forms give, bit for bit.

* the safety puck's elbow point (four DH matrices in one array, no identity per sample) against
  the chain of products it replaces, and its speed (the root of a dot) against
  ``np.linalg.norm``;
* the bus's per-group device table against asking every device, across GRPA/B/C changes;
* a bus without faults (which skips asking the fault set) against one whose faults never fire;
* the wire model's schedule (durations per DLC, reckoned once) against ``frame_bits`` per frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from emu_host import Host, open_host

from emulators.wam_puck.bus import WamBusEmulator
from emulators.wam_puck.config import BusConfig, FaultConfig, PendantConfig, SafetyConfig
from emulators.wam_puck.safety import SafetyPuck, elbow_point
from emulators.wam_puck.timing import WireModel
from wamcell.clock import RealClock, run_sim
from wamcell.links.memory import MemoryBus, frame_bits
from wamcell.protocols import puck as codec
from wamcell.protocols.frame import CanFrame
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


async def _traffic(h: Host) -> list[tuple[float, str]]:
    """A few cycles of a host's traffic and what came back, with times, s."""
    await h.wake(*range(1, 8))
    out: list[tuple[float, str]] = []
    for i in range(6):
        for frame in (codec.make_get(4, 48, group=True), codec.make_torques(1, [i, -i, 0, 3]),
                      codec.make_torques(2, [7, 0, -7]), codec.make_get(10, 8), codec.make_get(i + 1, 48)):
            out += [(f.timestamp, str(f)) for f in await h.ask(frame, window=0.002, broadcasts=True)]
    return out


def _run_traffic(faults: list[FaultConfig]) -> tuple[list[tuple[float, str]], dict[str, int]]:
    async def main() -> tuple[list[tuple[float, str]], dict[str, int]]:
        h = await open_host(BusConfig(faults=tuple(faults)))
        try:
            return await _traffic(h), dict(h.emu.stats)
        finally:
            await h.close()

    return run_sim(main())


def test_a_bus_without_faults_is_one_whose_faults_never_fire() -> None:
    never = [FaultConfig(kind=kind, puck=31) for kind in  # no puck 31 on the bus
             ("drop", "delay", "duplicate", "corrupt", "stuck_position", "wrong_vers")]
    never += [FaultConfig(kind=kind, start_s=1e6) for kind in ("tx_loss", "bus_off")]  # not yet
    plain, plain_stats = _run_traffic(never)
    fast, fast_stats = _run_traffic([])
    assert fast == plain and fast_stats == plain_stats
    assert len(fast) > 6 * 9  # replies and MODE answers came
    fired, _ = _run_traffic([FaultConfig(kind="drop", puck=3, prop=48)])
    assert fired != fast  # the comparison sees a reply that is missing


def _plain_schedule(wire: WireModel, frames: list[tuple[float, CanFrame]]) -> list[tuple[float, CanFrame]]:
    """The schedule the table replaced: frame_bits per frame, max() of the ready and free times."""
    out = []
    for ready, frame in sorted(frames, key=lambda rf: (rf[0], rf[1].can_id)):
        d = frame_bits(frame, stuffing=wire.stuffing) / wire.bit_rate
        start = max(ready, wire.free_at)
        wire.free_at = start + d
        wire.busy_total += d
        wire._cycle_busy += d
        out.append((wire.free_at, frame))
    return out


def test_wire_schedule_is_frame_bits_per_frame() -> None:
    rng = np.random.default_rng(8)
    for stuffing in (True, False):
        for bit_rate in (1e6, 5e5, 333333.0):
            fast, plain = WireModel(bit_rate, stuffing=stuffing), WireModel(bit_rate, stuffing=stuffing)
            for n in range(9):
                frame = CanFrame(0x423, bytes(n))
                assert fast.duration(frame) == frame_bits(frame, stuffing=stuffing) / bit_rate
            t = 0.0
            for _ in range(300):
                t += float(rng.uniform(0.0, 3e-3))
                batch = [(t + float(rng.choice([0.0, 0.0, 1e-4, -2e-4])),
                          CanFrame(int(rng.integers(0, 0x800)), bytes(int(rng.integers(0, 9)))))
                         for _ in range(int(rng.integers(0, 9)))]
                assert fast.schedule(batch) == _plain_schedule(plain, batch)
                assert (fast.free_at, fast.busy_total, fast._cycle_busy) == \
                    (plain.free_at, plain.busy_total, plain._cycle_busy)

