"""The plant's cheap paths give the plant's own numbers, bit for bit.

* the substep on reused buffers against the plain form (the previous implementation, kept
  here as the reference), with friction, hard stops and a grasp (the contacts run through
  the same code in both; the scenario runs compare those);
* :meth:`Plant.truth_sample` against :meth:`Plant.truth`;
* :meth:`Plant.hold_arm` against ``set_state`` with the arm's slices changed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from emulators.plant.config import TYPICAL_RAIL, TYPICAL_WAM_JOINTS, PlantConfig
from emulators.plant.friction import friction_damping, stop_damping, stop_force
from emulators.plant.plant import Plant
from emulators.plant.wam_cell import wam_cell


def _plain_substep(p: Plant) -> None:
    """The substep as first written (allocating each time): the reference."""
    model, h, q, v = p._model, p._h, p._q, p._v
    damping = np.zeros(model.nv)
    tau = p._tau.copy()
    if p._has_friction:
        fi = p._fi
        damping[fi] = friction_damping(v[fi], p._fc_f, p._fv_f, p._vs_f)
    si = p._si
    qs = q[si]
    if (qs < p._lo).any() or (qs > p._hi).any():
        tau[si] += stop_force(qs, p._lo, p._hi, p._k)
        damping[si] += stop_damping(qs, p._lo, p._hi, p._c)
    model.armature = p._arm0 + h * damping
    tau -= damping * v
    if p._contacts or p._pushed:
        tau += p._contact_forces(q, v)
    if p.grasps.active:
        a = pin.constraintDynamics(model, p._data, q, v, tau, p.grasps.models, p.grasps.datas, p._prox)
    else:
        a = pin.aba(model, p._data, q, v, tau)
    v += h * a
    p._q = pin.integrate(model, q, h * v)
    for body in p._contacts:
        body.advance(h)


def _rough(ideal: Callable[..., PlantConfig]) -> PlantConfig:
    arm = dataclasses.replace(ideal().left, joints=TYPICAL_WAM_JOINTS, rail=TYPICAL_RAIL)
    return ideal(left=arm, right=arm)


def _drive(p: Plant, k: int) -> None:
    for arm in (0, 1):  # large enough to run joints into their stops
        p.set_joint_torques(arm, 40.0 * np.sin(np.arange(7) + 0.05 * k))
        p.set_rail_force(arm, 300.0 * np.cos(0.03 * k))


def test_the_buffered_substep_is_bit_identical_to_the_plain_one(ideal: Callable[..., PlantConfig]) -> None:
    fast, plain = wam_cell(_rough(ideal), grasped=True), wam_cell(_rough(ideal), grasped=True)
    fast.release(1)
    plain.release(1)
    hit_stops = False
    for k in range(300):
        _drive(fast, k)
        _drive(plain, k)
        fast._run(1)
        _plain_substep(plain)
        plain._steps += 1
        qs = plain._q[plain._si]
        hit_stops |= bool((qs < plain._lo).any() or (qs > plain._hi).any())
        assert np.array_equal(fast._q, plain._q) and np.array_equal(fast._v, plain._v), k
    assert hit_stops  # the stop branch was exercised
    assert np.abs(fast._v).max() > 0.1  # and it moved (friction damping at speed)


def test_truth_sample_is_truth(ideal: Callable[..., PlantConfig]) -> None:
    for grasped in (False, True):
        plant = wam_cell(ideal(), grasped=grasped)
        _drive(plant, 3)
        plant.step(0.01)
        full, sample = plant.truth(), plant.truth_sample()
        assert sample.time == full.time
        assert np.array_equal(sample.object_pose, full.object_pose)
        assert np.array_equal(sample.contact_wrench, full.contact_wrench)
        assert np.array_equal(sample.internal_wrench, full.internal_wrench)
        assert sample.contacts == full.contacts
        assert grasped == bool(np.any(sample.internal_wrench != 0.0))


def test_hold_arm_is_set_state_of_that_arm(ideal: Callable[..., PlantConfig]) -> None:
    a, b = wam_cell(ideal()), wam_cell(ideal())
    a.step(0.01)
    b.step(0.01)
    q0 = np.linspace(-0.5, 0.5, 7)
    layout = a.cell.arms[1]
    q, v = b.q, b.v
    q[layout.q_slice], v[layout.v_slice] = q0, 0.0
    b.set_state(q, v)
    a.hold_arm(1, q0)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)
    a.step(0.01)
    b.step(0.01)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)


def test_friction_on_an_index_array_is_the_slice_path(ideal: Callable[..., PlantConfig]) -> None:
    """The friction written straight into ``damping[fi]`` (a slice's view) against the copy
    path an index array takes: the same states."""
    view, copied = wam_cell(_rough(ideal), grasped=True), wam_cell(_rough(ideal), grasped=True)
    assert view._fi_view and isinstance(view._fi, slice)
    copied._fi = np.arange(copied._model.nv)[copied._fi]
    copied._fi_view = False
    for k in range(100):
        _drive(view, k)
        _drive(copied, k)
        view._run(1)
        copied._run(1)
        assert np.array_equal(view._q, copied._q) and np.array_equal(view._v, copied._v), k
    assert np.abs(view._v).max() > 0.1


def _plain_near(body: object, e0: tuple[float, float, float], e1: tuple[float, float, float]) -> bool:
    """The corner's broad phase as first written (numpy scalars, lists): the reference."""
    cfg, r = body.cfg, body._r  # type: ignore[attr-defined]
    ox = body._origin0[0] + body._shift[0]  # type: ignore[attr-defined]
    oy = body._origin0[1] + body._shift[1]  # type: ignore[attr-defined]
    oz = body._origin0[2]  # type: ignore[attr-defined]
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = body._rows  # type: ignore[attr-defined]
    xs, ys, zs = [], [], []
    for px, py, pz in (e0, e1):
        dx, dy, dz = px - ox, py - oy, pz - oz
        xs.append(ax * dx + ay * dy + az * dz)
        ys.append(bx * dx + by * dy + bz * dz)
        zs.append(cx * dx + cy * dy + cz * dz)
    if min(xs) > cfg.half_width or max(xs) < -cfg.half_width:
        return False
    lo_y, hi_y, lo_z, hi_z = min(ys), max(ys), min(zs), max(zs)
    floor = hi_y >= -cfg.depth and lo_y <= r and lo_z < r and hi_z > -r
    wall = lo_y < r and hi_y > -r and lo_z <= cfg.height and hi_z >= -r
    return bool(floor or wall)


def test_corner_broad_phase_is_the_plain_form() -> None:
    """Corner.near on plain floats (edge point made when the block moves) against the numpy
    scalar form, about the faces (touching and not, segments and single points) and after the block
    has moved."""
    from emulators.plant.config import CornerConfig
    from emulators.plant.contact import Corner
    from emulators.plant.geometry import axis_points

    r = 0.0637 / 2
    rng = np.random.default_rng(21)
    for kw in ({}, {"tilt_offset": (0.02, -0.03), "yaw": 0.3}):
        cfg = CornerConfig(position=(0.0, 0.8 + r, -r), **kw)  # type: ignore[arg-type]
        body = Corner(cfg, (0.002, -0.001, 0.001, 0.01), axis_points("x", 1.2, 0.0, 5), r, 9.81)
        seen = {True: 0, False: 0}
        for step in range(4000):
            if step % 500 == 0:  # the block moved: the broad phase follows
                body._shift = body._shift + rng.normal(scale=0.01, size=2)
                body._moved()
            c = np.array(body.origin) + rng.normal(scale=0.08, size=3)
            d = rng.normal(size=3)
            e0 = tuple((c - 0.6 * d).tolist())
            e1 = tuple((c + 0.6 * d).tolist())
            if step % 50 == 0:  # a point, not a segment
                e1 = e0
            got = body.near(e0, e1)  # type: ignore[arg-type]
            assert type(got) is bool and got == _plain_near(body, e0, e1), step  # type: ignore[arg-type]
            seen[got] += 1
        assert min(seen.values()) > 200


def test_contact_forces_return_to_zeros_when_the_push_ends(ideal: Callable[..., PlantConfig]) -> None:
    """The contact torques are zeroed only after something wrote them: a push, then none."""
    p = wam_cell(ideal(), grasped=True)
    ov = p.cell.object_v
    assert not p._contact_forces(p._q, p._v).any()
    p.apply_object_wrench([1.0, -2.0, 3.0], [0.1, 0.2, -0.3])
    pushed = p._contact_forces(p._q, p._v).copy()
    assert pushed[ov:ov + 6].any() and not pushed[:ov].any()
    p.apply_object_wrench([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert not p._contact_forces(p._q, p._v).any()
    p.step(0.01)
    assert not p._contact_forces(p._q, p._v).any()
