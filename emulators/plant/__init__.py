"""The workcell plant: the physical world behind the emulated pucks and rails (issue 6).

One deterministic model of the cell -- two WAMs, each on its rail, holding one object, in an
environment -- stepped at a fixed substep and read by the device emulators through the
contracts of :mod:`emulators.physics`.

Build::

    from emulators.plant import PlantConfig, wam_cell, planar_cell, ports, run_plant
    plant = wam_cell(PlantConfig(object=EXPERIMENT_1_OBJECT, corner=CornerConfig()),
                     grasped=True)               # two WAMs + rails + object (4.2.1)
    planar = planar_cell(PlanarConfig())         # the 2-D cell of 4.1.1

Drive and read (arm 0 = left, 1 = right)::

    plant.set_joint_torques(0, tau)              # N·m, joint side, saturated
    plant.set_rail_force(0, f)                   # N
    plant.step(0.002)                            # whole substeps (default 0.5 ms)
    plant.joint_positions(0), plant.rail_position(0)
    plant.grasp(1); plant.release(1)             # the hands (A.3 grasp state)
    truth = plant.truth()                        # object pose, contact wrench, squeeze force

Devices::

    for name, (arm, rail) in ports(plant).items(): ...   # JointPlant / RailAxis per arm
    await run_plant(plant, clock, 0.001)                  # keeps it in step with a Clock

Modules: :mod:`.config` (frozen, TOML-loadable), :mod:`.plant` (the integrator),
:mod:`.wam_cell`, :mod:`.planar`, :mod:`.assembly` (one pinocchio model), :mod:`.grasp`
(rigid grasps, the stand), :mod:`.contact` (corner, bar), :mod:`.friction` (5.1),
:mod:`.reality`, :mod:`.truth`, :mod:`.ports`, :mod:`.ik`, :mod:`.geometry`.
"""

from emulators.plant.config import (
    TYPICAL_RAIL,
    TYPICAL_WAM_JOINTS,
    ArmSetup,
    BarConfig,
    CornerConfig,
    GraspConfig,
    JointReality,
    ObjectConfig,
    PlantConfig,
    Pose,
    RailReality,
)
from emulators.plant.planar import PlanarConfig, planar_cell
from emulators.plant.plant import Plant
from emulators.plant.ports import ArmPort, RailPort, ports, run_plant
from emulators.plant.truth import PlantTruth
from emulators.plant.wam_cell import (
    EXPERIMENT_1_GRASPS,
    EXPERIMENT_1_OBJECT,
    EXPERIMENT_2_GRASPS,
    EXPERIMENT_2_OBJECT,
    wam_cell,
)

__all__ = [
    "EXPERIMENT_1_GRASPS", "EXPERIMENT_1_OBJECT", "EXPERIMENT_2_GRASPS", "EXPERIMENT_2_OBJECT",
    "TYPICAL_RAIL", "TYPICAL_WAM_JOINTS", "ArmPort", "ArmSetup", "BarConfig", "CornerConfig",
    "GraspConfig", "JointReality", "ObjectConfig", "PlanarConfig", "Plant", "PlantConfig",
    "PlantTruth", "Pose", "RailPort", "RailReality", "planar_cell", "ports", "run_plant",
    "wam_cell",
]
