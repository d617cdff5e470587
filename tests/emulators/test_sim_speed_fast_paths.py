"""Per-cycle fast paths give the numbers of the plain forms they replace, bit for bit.

* ``controller.fastmath.eigh`` (the J conditioning for telemetry) against ``numpy.linalg.eigh``;
* ``emulators.plant.truth.pinv`` (the truth record's internal forces) against
  ``numpy.linalg.pinv``, full rank and rank-deficient, and ``internal_forces`` (W filled in
  place) against ``internal_wrench``;
* the ring's pose codec on plain floats against its numpy form;
* the contact bodies' cross product against ``np.cross`` (values, memory order, and the sum a
  wrench takes over it), and the truth record's norm against ``np.linalg.norm``;
* the corner's wrench (touching points found on plain floats, reports made when read) and the
  point forces (einsum without its wrapper) against their plain forms, reports included;
* the Galil interpreter's memoised parse: errors still raise each time.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controller import fastmath
from daemons.arm.ring import _flat, _matrix_to_pose_array, matrix_to_pose, pose_to_matrix
from emulators.cell import _norm
from emulators.plant.config import CornerConfig
from emulators.plant.contact import ContactReport, Corner, _cross, _point_forces, _scalar
from emulators.plant.geometry import axis_points
from emulators.plant.truth import grasp_matrix, internal_forces, internal_wrench, pinv
from wamcell.protocols.galil.tables import CommandError


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_eigh_is_numpys() -> None:
    rng = np.random.default_rng(11)
    for _ in range(500):
        j = rng.normal(size=(6, 7))
        m = j @ j.T
        w, v = fastmath.eigh(m)
        w0, v0 = np.linalg.eigh(m)
        assert _same(w, w0) and _same(v, v0)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_eigh_raises_like_numpy_where_it_cannot_converge() -> None:
    m = np.full((3, 3), np.nan)
    with pytest.raises(np.linalg.LinAlgError):
        fastmath.eigh(m)


def test_pinv_is_numpys() -> None:
    rng = np.random.default_rng(12)
    for i in range(500):
        w = grasp_matrix(rng.normal(size=3), [rng.normal(size=3), rng.normal(size=3)])
        if i % 2:
            w = rng.normal(size=(6, 12))
        assert _same(pinv(w), np.linalg.pinv(w))
    low = np.zeros((6, 12))
    low[0, 0] = 1.0
    assert _same(pinv(low), np.linalg.pinv(low))
    assert _same(pinv(np.zeros((6, 12))), np.linalg.pinv(np.zeros((6, 12))))
    cut = 0
    for _ in range(50):  # a row repeated: a singular value of rounding size, below the cutoff
        dup = rng.normal(size=(6, 12))
        dup[5] = dup[4] * 3.0
        s = np.linalg.svd(dup, compute_uv=False)
        cut += bool(0.0 < s[-1] <= 1e-15 * s[0])
        assert _same(pinv(dup), np.linalg.pinv(dup))
    assert cut > 10  # the zeroing of small singular values was exercised


def test_internal_forces_are_internal_wrenchs() -> None:
    rng = np.random.default_rng(19)
    for i in range(500):
        p_o, p_1, p_2 = (rng.normal(size=3) for _ in range(3))
        if i % 7 == 0:
            p_1 = p_o.copy()  # a zero lever arm: skew of zeros (and -0.0)
        f = rng.normal(size=12) * 10.0 ** rng.uniform(-3, 3)
        want, _ = internal_wrench(p_o, [p_1, p_2], [f[:6], f[6:]])
        assert _same(internal_forces(p_o, p_1, p_2, f), want)


def test_ring_pose_codec_on_floats_is_the_numpy_form() -> None:
    rng = np.random.default_rng(13)
    specials = [np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0]), np.diag([-1.0, 1.0, -1.0, 1.0]),
                np.diag([-1.0, -1.0, 1.0, 1.0]), np.zeros((4, 4))]
    for i in range(2000):
        q = rng.normal(size=4)
        p = tuple(rng.normal(size=3).tolist())
        quat = tuple(q.tolist())
        flat = _flat(p, quat)
        assert flat == tuple(float(v) for v in pose_to_matrix(p, quat).ravel())
        m = np.array(flat).reshape(4, 4) if i % 3 else specials[i % len(specials)]
        assert matrix_to_pose(m) == _matrix_to_pose_array(m)


def test_galil_memoised_parse_still_refuses_each_time() -> None:
    from emulators.galil1816 import interpreter

    interpreter._parse("TPX")
    assert interpreter._parse("TPX") is interpreter._parse("TPX")
    for _ in range(2):
        with pytest.raises(CommandError):
            interpreter._parse("QQ(((")


def test_contact_cross_is_np_cross_with_its_layout() -> None:
    rng = np.random.default_rng(14)
    for _ in range(2000):
        n = int(rng.integers(1, 32))
        a, b, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=3)
        for x, y in ((w, a), (a, b), (w, b[0])):
            got, want = _cross(x, y), np.cross(x, y)
            assert _same(got, want) and got.strides == want.strides
            if got.ndim == 2:  # the wrench's moment: a sum over the points
                assert _same(got.sum(axis=0), want.sum(axis=0))


def test_truth_norm_is_numpys() -> None:
    rng = np.random.default_rng(15)
    for _ in range(5000):
        x = rng.normal(size=3) * 10.0 ** rng.uniform(-100, 100)
        assert _norm(x) == float(np.linalg.norm(x))
    assert _norm(np.zeros(3)) == 0.0


# --- the corner's wrench: the plain form it replaces, kept here to hold it bit for bit ----------

def _plain_point_forces(normals: np.ndarray, pen: np.ndarray, vel: np.ndarray, *, k: float,
                        c: float, mu: float, v_s: float, h_over_m: float) -> np.ndarray:
    vn = np.einsum("ij,ij->i", vel, normals)
    fn = np.maximum(k * pen - c * vn, 0.0)
    vt = vel - vn[:, None] * normals
    v_reg = np.maximum(v_s, mu * fn * h_over_m)
    speed = np.sqrt(np.einsum("ij,ij->i", vt, vt) + v_reg * v_reg)
    out: np.ndarray = fn[:, None] * normals - (mu * fn / speed)[:, None] * vt
    return out


class _PlainCorner(Corner):
    """The corner with the array masks, ``np.cross``, a report made every substep and the
    edge point recomputed on every call: the form before the fast path."""

    @property
    def report(self) -> ContactReport:
        return self._plain_report

    @report.setter
    def report(self, value: ContactReport) -> None:
        self._plain_report = value

    @property
    def origin(self) -> np.ndarray:
        out: np.ndarray = self._origin0 + np.array([self._shift[0], self._shift[1], 0.0])
        return out

    def wrench(self, rot: np.ndarray, center: np.ndarray, v_o: np.ndarray, w: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        cfg, r = self.cfg, self._r
        pts = center + self._pipe @ rot.T
        local = (pts - self.origin) @ self._rot
        inside = np.abs(local[:, 0]) <= cfg.half_width
        floor = inside & (local[:, 1] <= r) & (local[:, 1] >= -cfg.depth) \
            & (local[:, 2] < r) & (local[:, 2] > -r)
        wall = inside & (local[:, 2] <= cfg.height) & (local[:, 2] >= -r) \
            & (local[:, 1] > -r) & (local[:, 1] < r)
        n_f, n_w = int(floor.sum()), int(wall.sum())
        if n_f + n_w == 0:
            self.clear()
            return np.zeros(3), np.zeros(3)
        normals = np.empty((n_f + n_w, 3))
        normals[:n_f], normals[n_f:] = self._rot[:, 2], -self._rot[:, 1]
        pen = np.concatenate([r - local[floor, 2], r + local[wall, 1]])
        cpts = np.concatenate([pts[floor], pts[wall]]) - r * normals
        arm = cpts - center
        vel = v_o + np.cross(w, arm)
        f = _plain_point_forces(normals, pen, vel, k=cfg.stiffness, c=cfg.damping,
                                mu=cfg.friction, v_s=cfg.slip_velocity, h_over_m=self._h_over_m)
        force, moment = f.sum(axis=0), np.cross(arm, f).sum(axis=0)
        self._push = -force
        self.report = ContactReport(self.name, force, moment, n_f + n_w, float(pen.max()),
                                    np.array([self._shift[0], self._shift[1], 0.0]))
        return force, moment

    def clear(self) -> None:
        if self.report.points:
            self._push = np.zeros(3)
            self.report = ContactReport(self.name, displacement=np.array(
                [self._shift[0], self._shift[1], 0.0]))

    def advance(self, h: float) -> None:
        shift = self._shift
        super().advance(h)
        if self._shift is not shift:
            self.report = dataclasses.replace(self.report, displacement=np.array(
                [self._shift[0], self._shift[1], 0.0]))


def _same_report(a: ContactReport, b: ContactReport) -> bool:
    return (a.name == b.name and _same(a.force, b.force) and _same(a.moment, b.moment)
            and a.points == b.points and a.penetration == b.penetration
            and _same(a.displacement, b.displacement))


@pytest.mark.parametrize("kw", [{}, {"tilt_offset": (0.02, -0.03), "yaw": 0.3},
                                {"breakaway": 5.0, "sliding": 3.0}, {"movable": False}])
def test_corner_wrench_and_reports_are_the_plain_forms(kw: dict[str, object]) -> None:
    r = 0.0637 / 2
    cfg = CornerConfig(position=(0.0, 0.8 + r, -r), **kw)  # type: ignore[arg-type]
    pipe = axis_points("x", 1.2, 0.0, 5)
    args = (cfg, (0.002, -0.001, 0.001, 0.01), pipe, r, 9.81)
    fast, plain = Corner(*args, h_over_m=0.002), _PlainCorner(*args, h_over_m=0.002)
    rng = np.random.default_rng(16)
    touched = moved = 0
    for step in range(3000):
        # a pipe wandering about the corner: in and out of the floor, the wall and both
        rpy = rng.normal(scale=0.05, size=3)
        rot = pin.rpy.rpyToMatrix(*rpy)
        center = np.array([0.1, 0.8, 0.0]) + rng.normal(scale=0.02, size=3)
        if step % 97 == 0:
            center[rng.integers(0, 3)] = 0.0  # exact zeros on the way
        v, w = rng.normal(scale=0.3, size=3), rng.normal(scale=0.5, size=3)
        got, want = fast.wrench(rot, center, v, w), plain.wrench(rot, center, v, w)
        assert _same(got[0], want[0]) and _same(got[1], want[1])
        assert _same_report(fast.report, plain.report)
        touched += plain.report.points > 0
        for body in (fast, plain):
            body.advance(0.0005)
        moved += bool(plain.report.displacement.any())
        assert _same_report(fast.report, plain.report)
        assert _same(fast.origin, plain.origin) and _same(fast._push, plain._push)
        if step % 5 == 0:
            fast.clear()
            plain.clear()
            assert _same_report(fast.report, plain.report)
    assert touched > 100
    assert moved > 0 or not cfg.movable


def test_contact_point_forces_are_the_plain_form() -> None:
    rng = np.random.default_rng(17)
    for _ in range(2000):
        n = int(rng.integers(1, 11))
        normals, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        pen = rng.uniform(0.0, 0.01, size=n)
        kw = {"k": 2e4, "c": 100.0, "mu": 0.3, "v_s": 0.01, "h_over_m": float(rng.uniform(0, 0.01))}
        want = _plain_point_forces(normals, pen, vel, **kw)
        assert _same(_point_forces(normals, pen, vel, **kw), want)
        as_arrays = {name: _scalar(x) for name, x in kw.items()}  # the corner's constants
        assert _same(_point_forces(normals, pen, vel, **as_arrays), want)


def test_the_telemetrys_axis_conditioning_is_conditionings_axis() -> None:
    from controller.manipulability import axis_conditioning, conditioning
    from controller.model import wam7

    rng = np.random.default_rng(18)
    wam = wam7()
    cases = [wam.jacobian(rng.uniform(-2.0, 2.0, size=7)) for _ in range(300)]
    cases += [rng.normal(size=(6, 7)) for _ in range(300)]
    cases += [wam.jacobian(np.zeros(7)), np.zeros((6, 7))]  # singular: a σ of 0 (or below)
    low = rng.normal(size=(6, 7))
    low[5] = low[4]
    cases.append(low)
    for j in cases:
        got, want = axis_conditioning(j), conditioning(j).axis
        assert _same(got, want) and got.flags.owndata


def test_the_sim_clock_reads_the_running_loops_time_across_loops_and_threads() -> None:
    import asyncio
    import threading

    from wamcell.clock import LoopTime, SimClock, run_sim

    clock, lt = SimClock(), LoopTime()
    with pytest.raises(RuntimeError):  # no loop running: as get_running_loop
        clock.now()
    with pytest.raises(RuntimeError):
        lt()

    async def main(t: float) -> list[tuple[float, float, float]]:
        out = []
        for _ in range(3):
            await asyncio.sleep(t)
            want = asyncio.get_running_loop().time()
            out.append((clock.now(), lt(), want))
        return out

    for start in (0.0, 5.0):  # a second loop after the first: the cache follows it
        for got, got_lt, want in run_sim(main(0.25), start=start):
            assert got == want and got_lt == want
    with pytest.raises(RuntimeError):  # the loop is gone: no stale time
        clock.now()

    seen: list[tuple[float, float, float]] = []

    def other_thread() -> None:  # another thread's (real-time) loop
        async def one() -> None:
            seen.append((clock.now(), lt(), asyncio.get_running_loop().time()))
        asyncio.run(one())

    async def beside() -> float:
        t = threading.Thread(target=other_thread)
        t.start()
        t.join()
        return clock.now()

    assert run_sim(beside(), start=100.0) == 100.0
    a, b, c = seen[0]
    assert a <= b <= c < a + 1.0  # that thread's monotonic clock, read in order (not 100 s)


def test_a_restamped_frame_is_the_constructed_one() -> None:
    from wamcell.protocols.frame import CanFrame

    class Tagged(CanFrame):
        pass

    for frame in (CanFrame(0x401, b"\x01\x02", 3.0), CanFrame(0, b""), CanFrame(0x7FF, bytes(8))):
        got, want = frame.restamped(12.5), CanFrame(frame.can_id, frame.data, 12.5)
        assert type(got) is CanFrame and repr(got) == repr(want) and got == want
        assert got.timestamp == 12.5 and hash(got) == hash(want)
        with pytest.raises(AttributeError):
            got.timestamp = 1.0  # type: ignore[misc]
    tagged = Tagged(1, b"\x00").restamped(2.0)
    assert type(tagged) is CanFrame and tagged.timestamp == 2.0  # as CanFrame(...) made it


def test_hold_resting_in_place_is_the_state_set_state_made() -> None:
    """The real-time cell's per-substep rest (``SimCell.hold_resting``) writes the resting arms'
    posture into the plant in place; it leaves exactly the state the plain form made (copy the
    state, put each resting arm at its start posture and at rest, ``set_state``)."""
    from pathlib import Path

    from emulators.cell import SIDES, CellOptions, SimCell
    from wamcell.clock import SimClock, run_sim

    scenario = Path(__file__).parents[2] / "scenarios" / "insertion.toml"

    async def main() -> None:
        cell = SimCell(scenario, SimClock(), CellOptions(rest_task=False), devices="emulated")
        await cell.start()
        p = cell.plant
        rng = np.random.default_rng(7)
        q, v = p.q, p.v
        q[:16] += rng.normal(0.0, 0.1, 16)
        v[:] = rng.normal(0.0, 0.5, v.size)
        p.set_state(q, v)
        want_q, want_v = p.q, p.v  # the plain form
        for i, _ in enumerate(SIDES):
            layout = p.cell.arms[i]
            want_q[layout.q_slice] = cell.config_q0(i)
            want_v[layout.v_slice] = 0.0
        assert cell.hold_resting()
        assert np.array_equal(p.q, want_q) and np.array_equal(p.v, want_v)
        assert not np.array_equal(want_q, q)  # the test moved the arms: the hold had work to do
        await cell.stop()

    run_sim(main())
