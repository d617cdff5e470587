"""The emulated cell built from a scenario file: what of the scenario reaches the plant."""

from __future__ import annotations

import pytest

from emulators.cell import CONTACT_SAMPLES, plant_config, pregrasp_postures
from wamcell.scenario import load_named


def test_insertion_plant_has_the_real_object_corner_and_zero_errors() -> None:
    sc = load_named("insertion")
    cfg = plant_config(sc)
    assert cfg.object.mass == 1.72 and cfg.object.axis == "x" and cfg.object.samples == CONTACT_SAMPLES
    assert cfg.corner is not None and cfg.bar is None
    assert cfg.corner.offset == sc.environment.corner.offset  # type: ignore[union-attr]
    assert cfg.left.joints.encoder_offset == sc.arms[0].zero_error
    assert cfg.left.rail.initial_position == pytest.approx(314500 / 167954)
    assert cfg.grasp.stand_pose.position == sc.path.start.position
    assert cfg.left.joints.coulomb  # [plant] friction = "typical"


def test_transport_plant_simulates_the_physical_pipe_and_the_bar() -> None:
    sc = load_named("transport")
    cfg = plant_config(sc)
    assert cfg.object.axis == "y" and cfg.object.inertia[1] == pytest.approx(0.001082, rel=1e-3)
    assert cfg.bar is not None and cfg.bar.position == sc.environment.bar.position  # type: ignore[union-attr]


def test_arms_start_above_their_grasps() -> None:
    cfg = plant_config(load_named("insertion"))
    placed = pregrasp_postures(cfg, (0.0, 0.0, 0.1))
    assert len(placed.left.q0) == 7 and len(placed.right.q0) == 7


def test_the_truth_records_seat_follows_the_corner() -> None:
    """The seat is made again when the corner moves, the plain product then, a new array each
    record."""
    import math

    import numpy as np

    from emulators.cell import SimCell
    from emulators.plant.contact import Corner
    from wamcell.clock import SimClock, run_sim

    async def main() -> None:
        cell = SimCell(load_named("insertion"), SimClock())
        corner = next(b for b in cell.plant.contact_bodies if isinstance(b, Corner))

        def plain() -> np.ndarray:
            seat = np.zeros(4)
            rot = corner.rotation
            seat[:3] = corner.origin + rot @ cell._seat_offset
            seat[3] = math.atan2(rot[1, 0], rot[0, 0])
            return seat

        first, again = cell.truth_record()["seat"], cell.truth_record()["seat"]
        assert first.tobytes() == plain().tobytes() and again is not first
        first[:] = 0.0  # a record's seat is its own
        assert cell.truth_record()["seat"].tobytes() == plain().tobytes()
        corner._shift = corner._shift + np.array([1e-3, -2e-3])
        corner._moved()
        moved = cell.truth_record()["seat"]
        assert moved.tobytes() == plain().tobytes() and moved.tobytes() != again.tobytes()

    run_sim(main())
