"""From config to the plant's working tables: per-DOF reality, initial state, contact bodies.

Pure construction (no stepping): every random draw comes from the generator passed in, in a
fixed order (encoder offsets arm by arm, then the corner offset), so one seed gives one world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from emulators.plant.assembly import CellModel
from emulators.plant.config import ArmSetup, PlantConfig, Pose
from emulators.plant.contact import Bar, Corner, effective_mass_bound
from emulators.plant.geometry import AXES, axis_points, pose_matrix
from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]
Index = slice | npt.NDArray[np.intp]


def _per_joint(values: tuple[float, ...], dof: int, default: float) -> Vector:
    return np.array(values, dtype=np.float64) if values else np.full(dof, default)


def _index(ix: npt.NDArray[np.intp]) -> Index:
    """A slice (a view, cheaper every substep) when the indices are contiguous."""
    if ix.size and np.array_equal(ix, np.arange(ix[0], ix[-1] + 1)):
        return slice(int(ix[0]), int(ix[-1]) + 1)
    return ix


@dataclass(frozen=True, eq=False)
class DofTables:
    """Reality over the cell's velocity vector v (arms' joints and rails; the object has none).

    ``friction_ix`` selects the DOFs with friction and ``coulomb``/``viscous``/``stiction`` are
    their (5.1) parameters; ``stop_ix`` the DOFs with hard stops, at ``lower``/``upper`` with
    ``stiffness``/``damping``; ``rotor``: reflected motor inertia per DOF (all of v). Per arm:
    ``torque_limits`` (N·m per joint, inf = none), ``rail_limits`` (N), ``encoder_offsets``
    (rad, reading minus truth).
    """

    friction_ix: Index
    coulomb: Vector
    viscous: Vector
    stiction: Vector
    stop_ix: Index
    lower: Vector
    upper: Vector
    stiffness: Vector
    damping: Vector
    rotor: Vector
    torque_limits: tuple[Vector, ...]
    rail_limits: tuple[float, ...]
    encoder_offsets: tuple[Vector, ...]


def dof_tables(cell: CellModel, setups: Sequence[ArmSetup], rng: np.random.Generator
               ) -> DofTables:
    """The :class:`DofTables` of ``cell`` with one :class:`ArmSetup` per arm."""
    nv = cell.model.nv
    fc, fv, vs, rotor = np.zeros(nv), np.zeros(nv), np.ones(nv), np.zeros(nv)
    lo, hi, k, c = np.full(nv, -np.inf), np.full(nv, np.inf), np.zeros(nv), np.zeros(nv)
    limits, rail_limits, offsets = [], [], []
    for layout, setup in zip(cell.arms, setups, strict=True):
        j, s, n = setup.joints, layout.v_slice, layout.dof
        j.check_dof(n)
        fc[s], fv[s] = _per_joint(j.coulomb, n, 0.0), _per_joint(j.viscous, n, 0.0)
        vs[s] = j.stiction_velocity
        rotor[s] = _per_joint(j.rotor_inertia, n, 0.0)
        lo[s], hi[s], k[s], c[s] = layout.lower, layout.upper, j.stop_stiffness, j.stop_damping
        limits.append(_per_joint(j.torque_limit, n, np.inf))
        offsets.append(np.array(j.encoder_offset, dtype=np.float64) if j.encoder_offset
                       else rng.normal(0.0, 1.0, n) * j.encoder_offset_std)
        r = setup.rail
        rail_limits.append(r.force_limit if r.force_limit > 0 else math.inf)
        if layout.has_rail:
            i = layout.rail_v
            fc[i], fv[i], vs[i] = r.coulomb, r.viscous, r.stiction_velocity
            lo[i], hi[i], k[i], c[i] = r.travel[0], r.travel[1], r.stop_stiffness, r.stop_damping
    fi = _index(np.flatnonzero((fc > 0) | (fv > 0)))
    si = _index(np.flatnonzero(np.isfinite(lo) | np.isfinite(hi)))
    return DofTables(fi, fc[fi], fv[fi], vs[fi], si, lo[si], hi[si], k[si], c[si], rotor,
                     tuple(limits), tuple(rail_limits), tuple(offsets))


def initial_q(cell: CellModel, setups: Sequence[ArmSetup], stand: Pose) -> Vector:
    """The configuration at t = 0: each arm's ``q0`` and rail position, the object on the stand.

    ConfigError if a ``q0`` has the wrong length.
    """
    q: Vector = np.array(pin.neutral(cell.model), dtype=np.float64)
    for layout, setup in zip(cell.arms, setups, strict=True):
        if setup.q0:
            if len(setup.q0) != layout.dof:
                raise ConfigError(f"{layout.name}.q0 has {len(setup.q0)} angles",
                                  key=f"{layout.name}.q0", value=setup.q0,
                                  expected=f"{layout.dof} joint angles")
            q[layout.q_slice] = setup.q0
        if layout.has_rail:
            q[layout.rail_q] = setup.rail.initial_position
    pose = pose_matrix(stand)
    oq = cell.object_q
    if cell.planar:
        th = math.atan2(pose[1, 0], pose[0, 0])
        q[oq:oq + 4] = (pose[0, 3], pose[1, 3], math.cos(th), math.sin(th))
    else:
        q[oq:oq + 7] = pin.SE3ToXYZQUAT(pin.SE3(pose))
    return q


def contact_bodies(cfg: PlantConfig, planar: bool, rng: np.random.Generator
                   ) -> list[Corner | Bar]:
    """The environment of ``cfg``: the corner (its real pose drawn within the configured
    uncertainty) and the bar. ConfigError for contact bodies in the planar cell."""
    contacts: list[Corner | Bar] = []
    if (cfg.corner or cfg.bar) and planar:
        raise ConfigError("contact bodies need the 3-D cell", key="corner",
                          value="planar", expected="no corner/bar in the planar cell")
    obj = cfg.object
    pipe = axis_points(obj.axis, obj.length, obj.center, obj.samples)
    m_min = effective_mass_bound(obj.mass, obj.inertia, AXES[obj.axis],
                                 abs(obj.center) + obj.length / 2, obj.radius)
    stab = cfg.substep / m_min
    if cfg.corner is not None:
        cc = cfg.corner
        draw = rng.uniform(-1.0, 1.0, 4)
        off = (cc.offset[0] + draw[0] * cc.offset_bound[0],
               cc.offset[1] + draw[1] * cc.offset_bound[1],
               cc.offset[2] + draw[2] * cc.offset_bound[2],
               cc.yaw_offset + draw[3] * cc.yaw_offset_bound)
        contacts.append(Corner(cc, off, pipe, obj.radius, cfg.gravity, h_over_m=stab))
    if cfg.bar is not None:
        contacts.append(Bar(cfg.bar, pipe, obj.radius, h_over_m=stab))
    return contacts
