"""The 2-D cell of thesis 4.1.1: two planar revolute-revolute arms holding a 0.2 m object.

Geometry (Figure 4.1): bases 1.0 m apart on the x axis of {S} (at x = ∓0.5), links 0.5 m,
joints about z, so the arms move in the x-y plane (a horizontal table: gravity along -z does
no work). The thesis gives the arms no masses; we use uniform rods of ``link_masses``.

The object is a rod ``object_length`` long on a planar joint (x, y, θ). The thesis' object
was massless, "a stiff virtual spring between the two manipulator tool frames"; here it is a
light rigid rod pinned to both tool points (3-D point grasps: forces, no moments, as 4.1.1
specifies, so the closed chain keeps 4 + 3 - 4 = 3 DOF: the object pose (4.1)). The grasp
points are p_1 = [-0.1, 0] and p_2 = [0.1, 0] in the object frame -- the thesis prints
p_1 as "[-1 0]", which does not fit a 0.2 m object. The grasps are rigid (no compliance),
the limit of the thesis' stiff spring; the internal force along the rod is the squeeze force
of the ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from emulators.plant.assembly import ArmSpec, assemble
from emulators.plant.config import (
    ArmSetup,
    GraspConfig,
    JointReality,
    ObjectConfig,
    PlantConfig,
    Pose,
)
from emulators.plant.geometry import rot_z
from emulators.plant.plant import Plant
from wamcell.config import require
from wamcell.errors import ConfigError

ARM_NAMES = ("left", "right")


@dataclass(frozen=True)
class PlanarConfig:
    """The 2-D cell: geometry (m, kg), initial object pose (x, y, θ) in {S}, reality."""

    link_lengths: tuple[float, float] = (0.5, 0.5)
    link_masses: tuple[float, float] = (1.0, 1.0)
    base_separation: float = 1.0
    object_length: float = 0.2
    object_mass: float = 0.1
    object_pose: tuple[float, float, float] = (0.0, 0.5, 0.0)
    joints: JointReality = field(default_factory=JointReality)
    substep: float = 0.0005
    seed: int = 0
    grasped: bool = True

    def __post_init__(self) -> None:
        for name in ("link_lengths", "link_masses"):
            v = getattr(self, name)
            require(len(v) == 2 and all(isinstance(x, int | float) and math.isfinite(x) and x > 0
                                        for x in v), name, v, "2 numbers > 0")
        for name in ("base_separation", "object_length", "object_mass"):
            v = getattr(self, name)
            require(isinstance(v, int | float) and math.isfinite(v) and v > 0, name, v,
                    "a number > 0")


def rr_arm_model(name: str, base_x: float, lengths: tuple[float, float],
                 masses: tuple[float, float]) -> pin.Model:
    """One planar RR arm (joints ``{name}_j1``, ``{name}_j2``, tool frame ``{name}_tool``);
    links are uniform rods (m, kg)."""
    model = pin.Model()
    placement = pin.SE3(np.eye(3), np.array([base_x, 0.0, 0.0]))
    parent = 0
    for i, (length, mass) in enumerate(zip(lengths, masses, strict=True), start=1):
        rod = pin.Inertia(mass, np.array([length / 2, 0.0, 0.0]),
                          np.diag([1e-6, mass * length**2 / 12, mass * length**2 / 12]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"{name}_j{i}",
                                np.array([1e3]), np.array([1e3]), np.array([-1e9]),
                                np.array([1e9]))
        model.appendBodyToJoint(parent, rod, pin.SE3.Identity())
        placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
    model.addFrame(pin.Frame(f"{name}_tool", parent, 0, placement, pin.FrameType.OP_FRAME))
    return model


def rr_ik(base_x: float, lengths: tuple[float, float], target: tuple[float, float],
          outward: float) -> tuple[float, float]:
    """Joint angles putting the tip of an RR arm at ``target``; the elbow on the ``outward``
    side (sign of x relative to the base). ConfigError if the target is out of reach."""
    l1, l2 = lengths
    x, y = target[0] - base_x, target[1]
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(c2) > 1.0:
        raise ConfigError(f"target {target} out of reach of the arm at x = {base_x}",
                          key="object_pose", value=target, expected="a reachable pose")
    best: tuple[float, float] | None = None
    for sign in (1.0, -1.0):
        th2 = sign * math.acos(c2)
        th1 = math.atan2(y, x) - math.atan2(l2 * math.sin(th2), l1 + l2 * math.cos(th2))
        if best is None or math.cos(th1) * outward > math.cos(best[0]) * outward:
            best = (th1, th2)
    assert best is not None
    return best


def planar_cell(cfg: PlanarConfig | None = None) -> Plant:
    """Build the 2-D cell plant, both hands holding the object if ``cfg.grasped``."""
    cfg = cfg or PlanarConfig()
    half, lengths = cfg.base_separation / 2, cfg.link_lengths
    bases = (-half, half)
    arms = [ArmSpec(n, rr_arm_model(n, b, lengths, cfg.link_masses), f"{n}_tool")
            for n, b in zip(ARM_NAMES, bases, strict=True)]
    ox, oy, th = cfg.object_pose
    lo = cfg.object_length
    obj = ObjectConfig(
        mass=cfg.object_mass,
        inertia=(1e-7, cfg.object_mass * lo**2 / 12, cfg.object_mass * lo**2 / 12),
        axis="x", length=lo, radius=0.01,
        grasps=(Pose(position=(-lo / 2, 0.0, 0.0)), Pose(position=(lo / 2, 0.0, 0.0))),
    )
    cell = assemble(arms, obj, 9.81, planar=True)
    rot = rot_z(th)
    tips = [(ox + rot[0, 0] * s * lo / 2, oy + rot[1, 0] * s * lo / 2) for s in (-1.0, 1.0)]
    q0 = [rr_ik(b, lengths, tip, math.copysign(1.0, b)) for b, tip in zip(bases, tips, strict=True)]
    pcfg = PlantConfig(
        substep=cfg.substep, seed=cfg.seed,
        left=ArmSetup(q0=q0[0], joints=cfg.joints), right=ArmSetup(q0=q0[1], joints=cfg.joints),
        object=obj,
        grasp=GraspConfig(stand_pose=Pose(position=(ox, oy, 0.0),
                                          rotation=tuple(rot.flatten().tolist()))),
    )
    plant = Plant(cell, pcfg)
    if cfg.grasped:
        plant.grasp(0)
        plant.grasp(1)
    return plant
