"""Contact bodies push back with their stiffness; the corner slides when pushed too hard."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ConfigMaker

from emulators.plant.config import BarConfig, CornerConfig, GraspConfig, Pose
from emulators.plant.contact import Bar, Corner
from emulators.plant.wam_cell import wam_cell

R = 0.0637 / 2
ZERO = np.zeros(3)


def _corner(**kw: object) -> Corner:
    cfg = CornerConfig(position=(0.0, 0.0, 0.0), **kw)  # type: ignore[arg-type]
    return Corner(cfg, (0.0, 0.0, 0.0, 0.0), R, 9.81)


def test_corner_floor_pushes_up_with_its_stiffness() -> None:
    corner = _corner()
    delta = 1e-3
    pts = np.array([[0.0, -0.1, R - delta]])
    force, moment = corner.wrench(pts, pts[0], ZERO, ZERO)
    assert force == pytest.approx([0.0, 0.0, corner.cfg.stiffness * delta])
    # the force acts on the pipe surface, r below the axis point: no moment about it
    assert moment == pytest.approx(ZERO, abs=1e-12)
    assert corner.report.points == 1 and corner.report.penetration == pytest.approx(delta)


def test_corner_wall_pushes_back_along_minus_y() -> None:
    corner = _corner(stiffness=5e4)
    pts = np.array([[0.2, -(R - 2e-3), 0.1]])
    force, _ = corner.wrench(pts, ZERO, ZERO, ZERO)
    assert force == pytest.approx([0.0, -5e4 * 2e-3, 0.0])


def test_corner_yaw_and_offset_move_its_faces() -> None:
    corner = Corner(CornerConfig(position=(0.0, 0.0, 0.0)), (0.1, 0.0, 0.0, np.pi / 2), R, 9.81)
    # yawed 90° and shifted 0.1 m in x: the edge runs along y, the wall (solid at x < 0.1)
    # faces +x
    pts = np.array([[0.1 + R - 1e-3, 0.0, 0.1]])
    force, _ = corner.wrench(pts, ZERO, ZERO, ZERO)
    assert force == pytest.approx([corner.cfg.stiffness * 1e-3, 0.0, 0.0], abs=1e-9)


def test_no_contact_no_force() -> None:
    corner = _corner()
    force, moment = corner.wrench(np.array([[0.0, -0.2, 0.2]]), ZERO, ZERO, ZERO)
    assert not force.any() and not moment.any() and corner.report.points == 0


def test_contact_friction_opposes_sliding() -> None:
    corner = _corner(friction=0.4, damping=0.0)
    pts = np.array([[0.0, -0.1, R - 1e-3]])
    force, _ = corner.wrench(pts, pts[0], np.array([0.5, 0.0, 0.0]), ZERO)
    fn = corner.cfg.stiffness * 1e-3
    assert force[2] == pytest.approx(fn)
    assert force[0] == pytest.approx(-0.4 * fn, rel=1e-3)  # |v_t| = 50 slip velocities


def test_contact_damping_adds_to_the_spring_while_pressing() -> None:
    corner = _corner(damping=200.0)
    pts = np.array([[0.0, -0.1, R - 1e-3]])
    force, _ = corner.wrench(pts, pts[0], np.array([0.0, 0.0, -0.01]), ZERO)
    assert force[2] == pytest.approx(corner.cfg.stiffness * 1e-3 + 200.0 * 0.01)


def test_bar_pushes_back_with_its_stiffness() -> None:
    cfg = BarConfig(position=(0.5, 0.2), radius=0.0125, stiffness=1e5)
    bar = Bar(cfg, R)
    delta = 5e-4
    y = 0.2 - (R + 0.0125 - delta)
    pts = np.array([[0.0, y, 0.5], [1.0, y, 0.5]])
    force, moment = bar.wrench(pts, np.array([0.5, y, 0.5]), ZERO, ZERO)
    assert force == pytest.approx([0.0, -1e5 * delta, 0.0])
    assert moment == pytest.approx(ZERO, abs=1e-9)
    off_centre = bar.wrench(pts, np.array([0.3, y, 0.5]), ZERO, ZERO)[1]
    assert off_centre == pytest.approx([0.0, 0.0, -0.2 * 1e5 * delta])  # yaw moment, z of {S}


def test_object_rests_on_the_corner_floor_at_mg_over_k(ideal: ConfigMaker) -> None:
    # the stand is gone: the object drops onto the floor of a fixed corner just beneath it
    corner = CornerConfig(position=(0.0, 0.2, 0.6 - R), movable=False)
    plant = wam_cell(ideal(corner=corner, grasp=GraspConfig(stand=False)))
    plant.step(1.0)
    truth = plant.truth()
    n = plant.cfg.object.samples
    sink = 0.6 - truth.object_pose[2, 3]
    assert sink == pytest.approx(plant.cfg.object.mass * 9.81 / (n * corner.stiffness), rel=1e-3)
    assert truth.contact_wrench[2] == pytest.approx(plant.cfg.object.mass * 9.81, rel=1e-4)
    assert truth.contacts[0].points == n


@pytest.mark.parametrize(("push", "moves"), [(20.0, False), (60.0, True)])
def test_corner_slides_only_when_pushed_too_hard(ideal: ConfigMaker, push: float,
                                                 moves: bool) -> None:
    # object lying in the corner; push it into the wall (+y) with a constant force.
    # Threshold: static_friction * (block + object weight) = 0.5 * 6.78 * 9.81 = 33 N.
    corner = CornerConfig(position=(0.0, R, 0.6 - R))
    plant = wam_cell(ideal(corner=corner, grasp=GraspConfig(stand=False,
                                                             stand_pose=Pose((0.0, 0.0, 0.6)))))
    plant.step(0.2)
    plant.apply_object_wrench([0.0, push, 0.0], [0.0, 0.0, 0.0])
    plant.step(0.5)
    shift = plant.truth().contacts[0].displacement
    if moves:
        assert shift[1] > 0.01
    else:
        assert shift == pytest.approx(ZERO, abs=1e-12)
