"""The plant as the emulators see it: JointPlant/RailAxis ports, clock sync, determinism."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from controller.model import wam7
from emulators.physics import JointPlant, RailAxis
from emulators.plant.config import ArmSetup, CornerConfig, JointReality, PlantConfig, RailReality
from emulators.plant.plant import Plant
from emulators.plant.ports import ArmPort, RailPort, ports, run_plant
from emulators.plant.wam_cell import gravity_torques, wam_cell
from wamcell import wam_data
from wamcell.clock import SimClock, run_sim
from wamcell.errors import ConfigError, ControlError
from wamcell.transmission import thesis_transmission


def test_ports_implement_the_physics_contract(ideal: Callable[..., PlantConfig]) -> None:
    for arm, rail in ports(wam_cell(ideal())).values():
        assert isinstance(arm, JointPlant) and isinstance(rail, RailAxis)
        assert arm.dof == 7


def test_motor_counts_are_the_quantised_encoders(ideal: Callable[..., PlantConfig]) -> None:
    plant = wam_cell(ideal())
    arm, _ = ports(plant)["left"]
    tr = thesis_transmission()
    counts = np.array(arm.motor_counts())
    exact = tr.motor_counts(plant.joint_positions(0))
    assert np.all((counts <= exact) & (exact < counts + 1))
    assert tr.counts_to_joints(counts) == pytest.approx(plant.joint_positions(0), abs=2e-3)


def test_encoder_offsets_shift_the_readings_only(ideal: Callable[..., PlantConfig]) -> None:
    offset = (0.01, 0.0, 0.0, 0.0, 0.0, 0.0, -0.02)
    plant = wam_cell(ideal(left=ArmSetup(joints=JointReality(encoder_offset=offset))))
    assert plant.joint_positions(0) - plant.true_joint_positions(0) == pytest.approx(offset)


def test_bad_torques_are_refused_and_the_old_ones_stay(ideal: Callable[..., PlantConfig]) -> None:
    plant = wam_cell(ideal())
    arm = ArmPort(plant, 1)
    arm.set_joint_torques(np.ones(7))
    for bad in (np.ones(6), np.array([np.nan] * 7), np.array([1.0] * 6 + [-np.inf])):
        with pytest.raises(ControlError):
            arm.set_joint_torques(bad)
    plant.step(0.0005)
    ref = wam_cell(ideal())
    ref.set_joint_torques(1, np.ones(7))
    ref.step(0.0005)
    assert np.array_equal(plant.q, ref.q)
    with pytest.raises(ControlError):
        RailPort(plant, 0).set_force(float("inf"))


def test_motor_torques_saturate(ideal: Callable[..., PlantConfig]) -> None:
    limit = (5.0,) * 7
    plant = wam_cell(ideal(right=ArmSetup(joints=JointReality(torque_limit=limit))))
    free = wam_cell(ideal())
    for p in (plant, free):
        p.set_joint_torques(1, np.array([100.0, -100.0, 1.0, 0, 0, 0, 0]))
    clamped = wam_cell(ideal())
    clamped.set_joint_torques(1, np.array([5.0, -5.0, 1.0, 0, 0, 0, 0]))
    for p in (plant, free, clamped):
        p.step(0.01)
    assert np.array_equal(plant.q, clamped.q) and not np.array_equal(plant.q, free.q)


def test_rail_force_gives_the_arm_its_momentum(ideal: Callable[..., PlantConfig]) -> None:
    plant = wam_cell(ideal())
    for arm in (0, 1):
        plant.set_joint_torques(arm, gravity_torques(plant, arm))
    rail = RailPort(plant, 0)
    d0 = rail.position()
    rail.set_force(100.0)
    plant.step(0.1)
    model = plant.cell.model
    data = model.createData()
    pin.centerOfMass(model, data, plant.q, plant.v)
    root = model.getJointId("left_rail")
    # the only external force along x on the left sled + arm is the motor's: p_x = F t
    # (to first order in h: p = J_com(q) v is evaluated at the integrated q)
    assert data.mass[root] * data.vcom[root][0] == pytest.approx(100.0 * 0.1, rel=1e-4)
    wam = sum(link.mass for link in wam_data.LINKS) + wam_data.HAND.mass  # Barrett 2008: 20.7 kg
    assert data.mass[root] == pytest.approx(75.0 + wam, abs=1e-6)  # sled + WAM with hand
    assert rail.position() > d0 and rail.velocity() > 0


def test_rail_stops_at_its_travel_end(ideal: Callable[..., PlantConfig]) -> None:
    q0 = tuple(wam_cell(ideal()).true_joint_positions(0))
    rail_cfg = RailReality(initial_position=0.01, stop_damping=2e4)
    plant = wam_cell(ideal(left=ArmSetup(q0=q0, rail=rail_cfg)))
    for arm in (0, 1):
        plant.set_joint_torques(arm, gravity_torques(plant, arm))
    plant.set_rail_force(0, -500.0)
    plant.step(1.0)
    assert plant.rail_position(0) == pytest.approx(-0.02 - 500.0 / 1e6, abs=1e-4)


def _device_run(cfg_maker: Callable[..., PlantConfig], seed: int) -> tuple[bytes, tuple[float, ...]]:
    """The plant on simulated time, with a 500 Hz "controller" writing through the ports."""
    corner = CornerConfig(offset_bound=(0.01, 0.01, 0.0), yaw_offset_bound=0.05)
    joints = JointReality(coulomb=(0.5,) * 7, viscous=(0.1,) * 7, encoder_offset_std=0.005)
    cfg = cfg_maker(seed=seed, corner=corner, left=ArmSetup(joints=joints),
                    right=ArmSetup(joints=joints))
    plant = wam_cell(cfg, grasped=True)
    arms = ports(plant)
    wam = wam7()

    async def main() -> bytes:
        clock = SimClock()
        started = asyncio.Event()
        task = asyncio.create_task(run_plant(plant, clock, 0.001, started))
        await started.wait()
        t = clock.now()
        for k in range(200):
            for arm, _ in arms.values():  # gravity from what the encoders say
                arm.set_joint_torques(wam.gravity(arm.joint_positions()) + 0.2 * np.sin(0.05 * k))
            t += 0.002
            await clock.sleep_until(t)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        plant.sync()
        return plant.q.tobytes() + plant.v.tobytes()

    state = run_sim(main())
    assert plant.time == pytest.approx(0.4)
    return state, tuple(plant.joint_positions(0) - plant.true_joint_positions(0))


def test_two_runs_with_one_seed_are_bit_identical(ideal: Callable[..., PlantConfig]) -> None:
    a, offsets_a = _device_run(ideal, seed=11)
    b, offsets_b = _device_run(ideal, seed=11)
    c, offsets_c = _device_run(ideal, seed=12)
    assert a == b and offsets_a == offsets_b
    assert offsets_a != offsets_c and a != c


def test_sync_follows_the_clock_in_whole_substeps(ideal: Callable[..., PlantConfig]) -> None:
    plant = wam_cell(ideal())
    now = [0.0]
    plant.attach_clock(lambda: now[0])
    now[0] = 0.00124
    plant.sync()
    assert plant.time == pytest.approx(0.001)
    now[0] = 0.0015
    plant.sync()
    assert plant.time == pytest.approx(0.0015)


def test_a_bad_arm_index_is_a_config_error(ideal: Callable[..., PlantConfig]) -> None:
    plant = wam_cell(ideal())
    for call in (lambda: plant.grasp(2), lambda: plant.joint_positions(-1),
                 lambda: plant.set_rail_force(7, 1.0), lambda: plant.tool_wrench(3)):
        with pytest.raises(ConfigError, match="arm"):
            call()


def test_step_must_be_whole_substeps(ideal: Callable[..., PlantConfig]) -> None:
    plant: Plant = wam_cell(ideal())
    with pytest.raises(ConfigError):
        plant.step(0.0007)
    for bad in (-0.001, float("nan"), float("inf")):
        with pytest.raises(ConfigError):
            plant.step(bad)
    assert plant.time == 0.0
