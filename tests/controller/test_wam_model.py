"""controller.model: FK against the DH product, Jacobian against Paul's tool-frame formula and
finite differences, dynamics consistency."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from controller.model import WamModel, build_wam_pin_model, dh_transform, wam7
from wamcell import wam_data
from wamcell.errors import ControlError


def dh_chain(q: np.ndarray) -> list[np.ndarray]:
    """^0_i T for i = 0..7 and T (the last), by the product (3.1) of (2.20)."""
    out = [np.eye(4)]
    for row, th in zip(wam_data.DH_TABLE, q, strict=True):
        out.append(out[-1] @ dh_transform(row, th))
    out.append(out[-1] @ dh_transform(wam_data.TOOL_DH, 0.0))
    return out


def paul_tool_jacobian(q: np.ndarray) -> np.ndarray:
    """(2.29)/(2.30): column i from ^{i-1}_T T = [n o a p] (tool frame axes)."""
    chain = dh_chain(q)
    t_tool = chain[-1]
    cols = []
    for i in range(7):
        t = np.linalg.inv(chain[i]) @ t_tool  # ^{i-1}_T T (joint i turns about z_{i-1})
        n, o, a, p = t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3]
        cols.append([np.cross(p, n)[2], np.cross(p, o)[2], np.cross(p, a)[2], n[2], o[2], a[2]])
    return np.array(cols).T


def test_fk_matches_the_dh_product(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    for _ in range(20):
        q = random_q()
        assert np.allclose(wam.fk(q), dh_chain(q)[-1], atol=1e-12)


def test_zero_pose_points_straight_up(wam: WamModel) -> None:
    t = wam.fk(np.zeros(7))
    assert np.allclose(t[:3, 3], [0.0, 0.0, 0.55 + 0.3 + 0.0609 + 0.10])


def test_jacobian_matches_paul_in_the_tool_frame(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    for _ in range(20):
        q = random_q()
        r = wam.fk(q)[:3, :3]
        rot = np.block([[r, np.zeros((3, 3))], [np.zeros((3, 3)), r]])
        assert np.allclose(wam.jacobian(q), rot @ paul_tool_jacobian(q), atol=1e-12)


def test_jacobian_matches_finite_differences(wam: WamModel, random_q: Callable[[], np.ndarray]) -> None:
    q = random_q()
    h = 1e-6
    t0 = wam.fk(q)
    num = np.zeros((6, 7))
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        t1 = wam.fk(q + dq)
        num[:3, k] = (t1[:3, 3] - t0[:3, 3]) / h
        num[3:, k] = pin.log3(t1[:3, :3] @ t0[:3, :3].T) / h  # rotation in base axes
    assert np.allclose(wam.jacobian(q), num, atol=1e-5)


def test_rnea_is_mass_times_acceleration_plus_bias(
    wam: WamModel, random_q: Callable[[], np.ndarray], rng: np.random.Generator
) -> None:
    q, qd, qdd = random_q(), rng.normal(size=7), rng.normal(size=7)
    m = wam.mass(q)
    assert np.allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    bias = wam.rnea(q, qd, np.zeros(7))
    assert np.allclose(wam.rnea(q, qd, qdd), m @ qdd + bias, atol=1e-10)
    assert np.allclose(wam.rnea(q, np.zeros(7), np.zeros(7)), wam.gravity(q))


def test_gravity_is_the_gradient_of_potential_energy(
    wam: WamModel, random_q: Callable[[], np.ndarray]
) -> None:
    """G(q) = dV/dq with V = Σ m g z_com: gravity acts along -z of the base."""
    model = wam.pin_model
    data = model.createData()
    q = random_q()
    h = 1e-6

    def potential(qq: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(model, data, qq))

    grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(7)])
    assert np.allclose(wam.gravity(q), grad, atol=1e-6)
    total = sum(link.mass for link in wam_data.LINKS) + wam_data.HAND.mass
    assert potential(np.zeros(7)) > 0
    assert float(pin.computeTotalMass(model)) == pytest.approx(total)


def test_hand_adds_its_mass(random_q: Callable[[], np.ndarray]) -> None:
    q = random_q()
    with_hand, bare = wam7(hand=True), wam7(hand=False)
    assert not np.allclose(with_hand.gravity(q), bare.gravity(q))
    assert float(pin.computeTotalMass(with_hand.pin_model) - pin.computeTotalMass(bare.pin_model)) \
        == pytest.approx(wam_data.HAND.mass)


def test_joint_limits_come_from_table_c1(wam: WamModel) -> None:
    lo = [lim.lower for lim in wam_data.JOINT_LIMITS]
    hi = [lim.upper for lim in wam_data.JOINT_LIMITS]
    assert np.allclose(wam.pin_model.lowerPositionLimit, lo)
    assert np.allclose(wam.pin_model.upperPositionLimit, hi)


def test_rail_model_moves_the_arm_along_x(random_q: Callable[[], np.ndarray]) -> None:
    model = build_wam_pin_model(hand=True, rail=True, sled_mass=50.0)
    data = model.createData()
    assert model.nq == 8
    q = random_q()
    tool = model.getFrameId("tool")
    pin.framesForwardKinematics(model, data, np.r_[0.7, q])
    p = data.oMf[tool].translation.copy()
    assert np.allclose(p, wam7().fk(q)[:3, 3] + [0.7, 0.0, 0.0])
    j = pin.computeFrameJacobian(model, data, np.r_[0.7, q], tool, pin.LOCAL_WORLD_ALIGNED)
    assert np.allclose(j[:, 0], [1, 0, 0, 0, 0, 0])
    assert np.allclose(j[:, 1:], wam7().jacobian(q))


def test_prefix_names_every_frame() -> None:
    model = build_wam_pin_model(rail=True, prefix="left_")
    assert model.existFrame("left_tool")
    assert model.names[1] == "left_rail"


def test_bad_shapes_raise_control_error(wam: WamModel) -> None:
    with pytest.raises(ControlError):
        wam.fk(np.zeros(6))
    with pytest.raises(ControlError):
        wam.rnea(np.zeros(7), np.zeros(7), np.zeros(8))
