"""The arm daemon's per-cycle fast paths give the results of the plain forms they replace, bit
for bit (issue 13):

* ``Layout.encode`` (one ``struct.pack`` of every value) against ``Layout.encode_fields`` (the
  field-by-field packing), NaN payloads, signed zeros and every field type included, and the
  same errors for a wrong count, a missing field or an integer out of range;
* ``Samples`` (doubles in an ``array.array``) against a numpy ring of the same size;
* ``fastmath``'s finiteness sum (``np.add.reduce`` without ``ndarray.sum``'s wrapper), and the
  daemon's rail clip (``fastmath.clip`` on a float) against ``np.clip``;
* the arm law's tool-from-object transform, inverted once, against ``frames.inverse``;
* the ring's pose of a record's 16 plain floats against ``matrix_to_pose`` of their array;
* the desired motion from one evaluation of the path against the two it took, and the
  stiffness tangent with K0 computed once against ``k0`` per call; the WAM's Jacobian as
  pinocchio returns it against its copy; the redundancy torques (the arm's projection made
  only where it is used) against the form that made it in every rail mode; a peer's health
  from its int bits against the flags.
"""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from controller import fastmath, frames
from controller import law as law_module
from controller.cell import CellArm, Kinematics, kinematics
from controller.law import ArmState, _redundancy
from controller.law import Gains as LawGains
from controller.model import wam7
from controller.nullspace import redundancy_torque
from controller.rail import rail_boundary_force
from controller.stiffness import TimeVaryingStiffness
from daemons.arm.control import ImpedanceLaw
from daemons.arm.ring import _FAULT_MASK, FAULT_BITS, flat_to_pose, matrix_to_pose
from daemons.arm.trajectory import cooperative_path
from daemons.loop import Samples
from daemons.telemetry import ARM_CYCLE, CELL_TRUTH, Field, Layout
from shm_ring import Health
from wamcell.errors import ControlError
from wamcell.scenario import load_named

#: every type the layouts know, as scalars and arrays
MIXED = Layout("t/Mixed", (
    Field("a"), Field("b", "uint32"), Field("c", "uint8"), Field("d", "float32"), Field("e", "int32"),
    Field("f", "int64"), Field("v", "float64", 5), Field("w", "float32", 3), Field("i", "uint32", 2),
    Field("j", "int32", 2), Field("k", "uint8", 3), Field("l", "int64", 2),
))

#: doubles whose bytes a conversion could change: NaNs with payloads and sign, signed zeros,
#: infinities, subnormals, the extremes
ODD = np.frombuffer(struct.pack("<4Q", 0x7FF8_0000_0000_0001, 0xFFF8_0000_0000_0000,
                                0x7FF0_0000_0000_0002, 0x0000_0000_0000_0001), dtype="<f8")
ODD = np.concatenate((ODD, [-0.0, 0.0, np.inf, -np.inf, 5e-324, 1.7976931348623157e308, -1e-300]))


def _values(layout: Layout, rng: np.random.Generator, odd: bool) -> dict[str, object]:
    out: dict[str, object] = {}
    for f in layout.fields:
        if f.type.startswith("float"):
            v = rng.normal(size=f.count) * 10.0 ** rng.integers(-8, 8)
            if odd:
                v = rng.choice(ODD, size=f.count)
            out[f.name] = float(v[0]) if f.count == 1 else v
        else:
            hi = {"uint8": 255, "uint32": 2**32 - 1}.get(f.type, 2**31 - 1)
            lo = 0 if f.type.startswith("uint") else -hi
            v = rng.integers(lo, hi, size=f.count, endpoint=True)
            out[f.name] = int(v[0]) if f.count == 1 else v.astype(float)
    return out


def _outcome(encode: Callable[[dict[str, object]], bytes], vals: dict[str, object]) -> bytes | str:
    try:
        return encode(vals)
    except (ValueError, OverflowError, struct.error) as e:
        return f"{type(e).__name__}: {e}"


@pytest.mark.parametrize("layout", [ARM_CYCLE, CELL_TRUTH, MIXED], ids=lambda x: x.name)
def test_one_pack_is_the_field_by_field_packing(layout: Layout) -> None:
    rng = np.random.default_rng(31)
    packed = 0
    for i in range(400):
        vals = _values(layout, rng, odd=i % 3 == 0)
        got, want = _outcome(layout.encode, vals), _outcome(layout.encode_fields, vals)
        assert got == want  # the bytes, or the same error (a double too large for a float32)
        packed += isinstance(got, bytes) and len(got) == layout.size
    assert packed > 300


def test_one_pack_takes_what_the_plain_packing_takes() -> None:
    rng = np.random.default_rng(32)
    vals = _values(ARM_CYCLE, rng, odd=False)
    # lists, tuples, (n, 1) and float32 arrays, numpy scalars: converted as before
    vals["q"] = list(np.asarray(vals["q"]))
    vals["qd"] = tuple(np.asarray(vals["qd"]).tolist())
    vals["tau"] = np.asarray(vals["tau"]).reshape(7, 1)
    vals["x"] = np.asarray(vals["x"], dtype=np.float32)
    vals["t"] = np.float64(0.25)
    vals["k"] = np.int64(7)
    assert ARM_CYCLE.encode(vals) == ARM_CYCLE.encode_fields(vals)


def test_one_pack_refuses_what_the_plain_packing_refuses() -> None:
    rng = np.random.default_rng(33)
    good = _values(ARM_CYCLE, rng, odd=False)
    short = {**good, "e": np.zeros(5)}
    missing = {k: v for k, v in good.items() if k != "manip"}
    too_big = {**good, "state": 256}
    for bad, exc in ((short, ValueError), (missing, KeyError), (too_big, struct.error)):
        with pytest.raises(exc):
            ARM_CYCLE.encode_fields(bad)
        with pytest.raises(exc):
            ARM_CYCLE.encode(bad)
    with pytest.raises(ValueError, match=r"ArmCycle\.e: 5 values, expected 6"):
        ARM_CYCLE.encode(short)


class _NumpySamples:
    """The plain form: the same window in a numpy array."""

    def __init__(self, size: int) -> None:
        self.a, self.n = np.zeros(size), 0

    def add(self, x: float) -> None:
        self.a[self.n % self.a.size] = x
        self.n += 1

    def values(self) -> np.ndarray:
        return self.a[:min(self.n, self.a.size)]


def test_samples_keep_the_doubles_a_numpy_ring_keeps() -> None:
    rng = np.random.default_rng(34)
    for size, n in ((1, 5), (100, 37), (100, 100), (100, 251), (1000, 5000)):
        fast, plain = Samples(size), _NumpySamples(size)
        for x in rng.normal(size=n) * 1e-4:
            fast.add(float(x))
            plain.add(float(x))
        fast.add(np.float64(ODD[0]))  # numpy scalars and odd doubles stored as they are
        plain.add(np.float64(ODD[0]))
        fast.add(-0.0)
        plain.add(-0.0)
        assert fast.n == plain.n and fast.values().tobytes() == plain.values().tobytes()
    empty = Samples(10)
    assert empty.percentiles_us("x") == {} and empty.values().size == 0


def test_sample_percentiles_are_those_of_the_numpy_ring() -> None:
    rng = np.random.default_rng(35)
    fast, plain = Samples(300), _NumpySamples(300)
    for x in rng.exponential(size=1000) * 1e-3:
        fast.add(float(x))
        plain.add(float(x))
    p50, p99 = np.percentile(plain.values(), (50, 99))
    assert fast.percentiles_us("c") == {"c_p50_us": float(p50) * 1e6, "c_p99_us": float(p99) * 1e6,
                                        "c_max_us": float(plain.values().max()) * 1e6}


def test_the_finiteness_sum_is_ndarray_sum() -> None:
    rng = np.random.default_rng(36)
    for shape in ((6,), (7,), (8,), (6, 7), (6, 6), (200,)):
        for scale in (1.0, 1e150, 1e307):  # 1e307: sums that overflow to inf like numpy's
            x = rng.normal(size=shape) * scale
            with np.errstate(over="ignore", invalid="ignore"):
                got, want = fastmath._add_reduce(x, None), x.sum()
            assert np.asarray(got).tobytes() == np.asarray(want).tobytes()


def test_the_rail_clip_is_np_clip() -> None:
    rng = np.random.default_rng(37)
    track = 1.8
    xs = [*rng.normal(size=500), *ODD, -0.0, 0.0, track, np.nextafter(track, 3.0)]
    for x in xs:
        got = float(fastmath.clip(float(x), 0.0, track))
        want = float(np.clip(float(x), 0.0, track))
        assert struct.pack("<d", got) == struct.pack("<d", want)


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_tool_from_object_transform_is_the_inverse_of_the_grasp(side: str) -> None:
    law = ImpedanceLaw(load_named("insertion"), side)
    assert law._tool_from_object.tobytes() == frames.inverse(law._object_tool).tobytes()


def test_the_ring_pose_of_plain_floats_is_matrix_to_pose() -> None:
    rng = np.random.default_rng(38)
    specials = [np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0]), np.diag([-1.0, 1.0, -1.0, 1.0]),
                np.diag([-1.0, -1.0, 1.0, 1.0]), np.zeros((4, 4)), np.full((4, 4), np.nan)]
    for i in range(3000):
        m = pin.SE3.Random().homogeneous if i % 4 else rng.normal(size=(4, 4)) * 10.0 ** rng.uniform(-3, 3)
        if i % 97 == 0:
            m = specials[i // 97 % len(specials)]
        want = matrix_to_pose(m)  # the array's rows as floats (and its numpy form where needed)
        got = flat_to_pose(tuple(m.ravel().tolist()))
        assert struct.pack("<7d", *got[0], *got[1]) == struct.pack("<7d", *want[0], *want[1])
        # numpy scalars (a record built from an array's items) take the array path: the same
        assert flat_to_pose(tuple(m.ravel())) == want or np.isnan(m).any()
    with pytest.raises(ValueError):  # not 16 values: refused as the reshape refused it
        flat_to_pose((1.0,) * 15)


def test_the_desired_motion_evaluates_the_path_once_with_the_same_numbers() -> None:
    traj = cooperative_path(load_named("insertion"))
    for t in np.linspace(-0.5, traj.duration + 1.0, 701):
        target, p = traj.sample_and_position(float(t))
        plain_p, _, _ = traj.path.sample(float(t))
        plain = traj.sample(float(t))
        assert p.tobytes() == plain_p.tobytes()
        for a, b in ((target.pose, plain.pose), (target.twist, plain.twist), (target.accel, plain.accel)):
            assert a.tobytes() == b.tobytes()


def test_the_stiffness_tangent_with_k0_once_is_k0_times_the_exponential() -> None:
    rng = np.random.default_rng(39)
    law = TimeVaryingStiffness(rng.uniform(1, 100, size=6), rng.uniform(0.001, 0.1, size=6))
    for _ in range(500):
        e = rng.normal(size=6) * 10.0 ** rng.uniform(-5, 0)
        plain = law.k0 * np.exp(np.abs(e) * (-1.0 / law.xi))
        assert law.tangent(e).tobytes() == plain.tobytes()
    k = law.secant(np.zeros(6), np.zeros(6))  # secant still writes into a fresh k0
    k[0] = -1.0
    assert law.tangent(np.zeros(6))[0] == law.k0[0] > 0


def test_the_wam_jacobian_without_a_copy_is_fresh_and_the_same() -> None:
    wam = wam7()
    rng = np.random.default_rng(40)
    kept = []
    for _ in range(200):
        q = rng.uniform(-2.0, 2.0, size=7)
        plain = np.array(pin.computeFrameJacobian(wam.pin_model, wam.pin_data, q, wam.tool_frame_id,
                                                  pin.LOCAL_WORLD_ALIGNED))
        j = wam.jacobian(q)
        assert j.tobytes() == plain.tobytes() and j.flags.c_contiguous and j.flags.owndata
        kept.append((j, plain))
    assert all(j.tobytes() == plain.tobytes() for j, plain in kept)  # later calls changed none


def _plain_redundancy(state: ArmState, gains: LawGains, arm: CellArm, kin: Kinematics
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``controller.law._redundancy`` as it was: the arm's projection made in every mode."""
    j8 = kin.j
    x_b = arm.tool_x_in_base(kin.p_st, state.rail)
    tau_phi = redundancy_torque(j8[:, 1:], j8[0, 1:] * arm.x_sign, x_b, state.q, gains.nullspace)
    limits = np.empty(8)
    limits[1:] = gains.joint_limits.torque(state.q)
    null = np.zeros(8)
    j = j8[:, 1:]
    null[1:] = tau_phi[1:] - j.T @ fastmath.solve(j @ j.T, j @ tau_phi[1:])
    if gains.rail_active and state.rail_ref is None:
        limits[0] = rail_boundary_force(state.rail, gains.rail_limits)
        return tau_phi - j8.T @ fastmath.solve(j8 @ j8.T, j8 @ tau_phi), limits
    if gains.rail_active:
        limits[0] = rail_boundary_force(state.rail, gains.rail_limits)
        ns = gains.nullspace
        null[0] = ns.k_offset * (x_b - ns.offset_des)
        return null, limits
    limits[0] = 0.0
    return null, limits


def test_the_redundancy_torques_are_those_of_the_plain_form_in_every_rail_mode() -> None:
    law = ImpedanceLaw(load_named("insertion"), "left")
    arm = law.coop
    rng = np.random.default_rng(41)
    base = LawGains(TimeVaryingStiffness(np.full(6, 10.0), np.full(6, 0.01)), np.ones(6))
    modes = [(base, None), (base, 0.7), (dataclasses.replace(base, rail_active=False), None)]
    for _ in range(300):
        q = np.array([0.1, -0.3, 0.05, 2.6, 0.1, -0.75, 0.2]) + rng.normal(size=7) * 0.3
        rail = float(rng.uniform(-0.05, 1.9))
        for gains, ref in modes:
            state = ArmState(q, rng.normal(size=7) * 0.1, rail, 0.01, ref)
            kin = kinematics(arm, state.q, state.qd, state.rail, state.rail_vel)
            got, want = _redundancy(state, gains, arm, kin), _plain_redundancy(state, gains, arm, kin)
            assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()


def test_an_admittance_cycle_still_solves_the_arms_system(monkeypatch: pytest.MonkeyPatch) -> None:
    """The arm's projection is unused with the sled as an admittance, but its solve stays: a
    singular arm Jacobian raises ControlError as before."""
    law = ImpedanceLaw(load_named("insertion"), "left")
    gains = LawGains(TimeVaryingStiffness(np.full(6, 10.0), np.full(6, 0.01)), np.ones(6))
    state = ArmState(np.array([0.1, -0.3, 0.05, 2.6, 0.1, -0.75, 0.2]), np.zeros(7), 0.9, 0.0)
    kin = kinematics(law.coop, state.q, state.qd, state.rail, state.rail_vel)
    sizes: list[int] = []

    def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        sizes.append(b.shape[0])
        if len(sizes) == 1:
            raise ControlError("singular linear system in the control law")
        return fastmath.solve(a, b)

    monkeypatch.setattr(law_module.fastmath, "solve", solve)
    with pytest.raises(ControlError):
        _redundancy(state, gains, law.coop, kin)
    assert sizes == [6]


def test_the_peer_health_from_int_bits_is_the_flags() -> None:
    for v in range(256):  # every health byte a record can carry
        h = Health(v)
        assert (not (int(h) & _FAULT_MASK)) is (not (h & FAULT_BITS))
    assert _FAULT_MASK and not _FAULT_MASK & int(Health.OVERRUN | Health.PEER_LOST | Health.SAFE_HOLD)
