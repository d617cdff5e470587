"""The workcell plant: one deterministic physical world for the emulators.

Integration: fixed substep h (``PlantConfig.substep``), semi-implicit (symplectic) Euler,

    (M + h·B)·a = τ - b(q, q̇) - B·q̇ + τ_stops + τ_contact + Jᵀλ,   J·a = -Baumgarte(e, ė)
    q̇⁺ = q̇ + h·a,   q⁺ = q ⊕ h·q̇⁺

with B the friction/stop damping of :mod:`emulators.plant.friction` (implicit, passed to
pinocchio as extra armature) and λ the grasp/stand constraint forces (:mod:`.grasp`), all in
one C++ call of pinocchio's ``constraintDynamics`` (``aba`` when nothing constrains the
object). Inputs (joint torques, rail forces) are a zero-order hold. A run depends only on the
config, its seed and the input sequence: two runs with one seed are bit-identical.

Time: the plant's time is ``steps·h`` exactly. ``step(dt)`` advances dt (a whole number of
substeps); with a clock attached (:meth:`attach_clock`), :meth:`sync` advances to the last
substep boundary not after ``clock.now()``, and the device ports sync before every read and
write, so an input acts from the substep in which it was set (never earlier than the last
boundary, never in the future) whoever steps the plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from emulators.plant.assembly import CellModel
from emulators.plant.config import ArmSetup, PlantConfig
from emulators.plant.contact import Bar, Corner
from emulators.plant.friction import friction_damping, stop_damping, stop_force
from emulators.plant.geometry import axis_points, pose_matrix, quat_to_matrix
from emulators.plant.grasp import GraspSet
from emulators.plant.truth import PlantTruth, internal_wrench
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]


def _per_joint(values: tuple[float, ...], dof: int, default: float) -> Vector:
    return np.array(values, dtype=np.float64) if values else np.full(dof, default)


class Plant:
    """Arms (with rails), the object and the environment, integrated together.

    ``cell`` is the joined model (:func:`emulators.plant.assembly.assemble`); the plant works
    on a copy. ``cfg.left``/``cfg.right`` go to ``cell.arms[0]``/``[1]``.
    """

    def __init__(self, cell: CellModel, cfg: PlantConfig) -> None:
        self.cfg = cfg
        self.cell = cell
        self._h = cfg.substep
        self._model = cell.model.copy()
        self._data = self._model.createData()
        self._rng = np.random.Generator(np.random.PCG64(cfg.seed))
        self._setups: tuple[ArmSetup, ...] = (cfg.left, cfg.right)[:len(cell.arms)]
        if len(self._setups) != len(cell.arms):
            raise ConfigError("the plant config describes two arms", key="arms",
                              value=len(cell.arms), expected="2 arms")
        nv = self._model.nv
        self._tau = np.zeros(nv)
        self._steps = 0
        self._now: Callable[[], float] | None = None
        self._t0 = 0.0
        self._prox = pin.ProximalSettings(1e-12, 1e-9, 3)
        self._setup_joints()
        self._q = self._initial_q()
        self._v = np.zeros(nv)
        self._contacts: list[Corner | Bar] = self._setup_contacts()
        obj = cfg.object
        self._pipe = axis_points(obj.axis, obj.length, obj.center, obj.samples)
        self._contact_tau = np.zeros(nv)
        self._push = np.zeros(6)
        self._pushed = False
        self.grasps = GraspSet(cell, self._model, self._data, cfg.grasp, obj.grasps)
        if cfg.grasp.stand:
            self.grasps.hold_on_stand(self._q)

    # --- construction -------------------------------------------------------------------

    def _setup_joints(self) -> None:
        """Per-DOF vectors over v: friction, rotor inertia, stops, saturation, offsets."""
        nv = self._model.nv
        fc, fv, vs = np.zeros(nv), np.zeros(nv), np.ones(nv)
        arm0 = np.zeros(nv)
        lo, hi, k, c = np.full(nv, -np.inf), np.full(nv, np.inf), np.zeros(nv), np.zeros(nv)
        self._limits: list[Vector] = []
        self._rail_limit: list[float] = []
        self._encoder_offset: list[Vector] = []
        for layout, setup in zip(self.cell.arms, self._setups, strict=True):
            j, s, n = setup.joints, layout.v_slice, layout.dof
            j.check_dof(n)
            fc[s], fv[s] = _per_joint(j.coulomb, n, 0.0), _per_joint(j.viscous, n, 0.0)
            vs[s] = j.stiction_velocity
            arm0[s] = _per_joint(j.rotor_inertia, n, 0.0)
            lo[s], hi[s], k[s], c[s] = layout.lower, layout.upper, j.stop_stiffness, j.stop_damping
            self._limits.append(_per_joint(j.torque_limit, n, np.inf))
            offset = (np.array(j.encoder_offset, dtype=np.float64) if j.encoder_offset
                      else self._rng.normal(0.0, 1.0, n) * j.encoder_offset_std)
            self._encoder_offset.append(offset)
            r = setup.rail
            self._rail_limit.append(r.force_limit if r.force_limit > 0 else np.inf)
            if layout.has_rail:
                i = layout.rail_v
                fc[i], fv[i], vs[i] = r.coulomb, r.viscous, r.stiction_velocity
                lo[i], hi[i], k[i], c[i] = r.travel[0], r.travel[1], r.stop_stiffness, r.stop_damping
        self._fc, self._fv, self._vs, self._arm0 = fc, fv, vs, arm0
        self._fi = np.flatnonzero((fc > 0) | (fv > 0))
        self._si = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        self._lo, self._hi, self._k, self._c = lo[self._si], hi[self._si], k[self._si], c[self._si]
        self._model.armature = arm0

    def _initial_q(self) -> Vector:
        q: Vector = np.array(pin.neutral(self._model), dtype=np.float64)
        for layout, setup in zip(self.cell.arms, self._setups, strict=True):
            if setup.q0:
                if len(setup.q0) != layout.dof:
                    raise ConfigError(f"{layout.name}.q0 has {len(setup.q0)} angles",
                                      key=f"{layout.name}.q0", value=setup.q0,
                                      expected=f"{layout.dof} joint angles")
                q[layout.q_slice] = setup.q0
            if layout.has_rail:
                q[layout.rail_q] = setup.rail.initial_position
        pose = pose_matrix(self.cfg.grasp.stand_pose)
        oq = self.cell.object_q
        if self.cell.planar:
            th = math.atan2(pose[1, 0], pose[0, 0])
            q[oq:oq + 4] = (pose[0, 3], pose[1, 3], math.cos(th), math.sin(th))
        else:
            q[oq:oq + 7] = pin.SE3ToXYZQUAT(pin.SE3(pose))
        return q

    def _setup_contacts(self) -> list[Corner | Bar]:
        cfg, out = self.cfg, []  # type: ignore[var-annotated]
        contacts: list[Corner | Bar] = out
        if (cfg.corner or cfg.bar) and self.cell.planar:
            raise ConfigError("contact bodies need the 3-D cell", key="corner",
                              value="planar", expected="no corner/bar in the planar cell")
        if cfg.corner is not None:
            cc = cfg.corner
            draw = self._rng.uniform(-1.0, 1.0, 4)
            off = (cc.offset[0] + draw[0] * cc.offset_bound[0],
                   cc.offset[1] + draw[1] * cc.offset_bound[1],
                   cc.offset[2] + draw[2] * cc.offset_bound[2],
                   cc.yaw_offset + draw[3] * cc.yaw_offset_bound)
            contacts.append(Corner(cc, off, cfg.object.radius, cfg.gravity))
        if cfg.bar is not None:
            contacts.append(Bar(cfg.bar, cfg.object.radius))
        return contacts

    # --- time ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Plant time, s (``steps * substep``)."""
        return self._steps * self._h

    @property
    def substep(self) -> float:
        return self._h

    def attach_clock(self, now: Callable[[], float]) -> None:
        """Follow ``now()`` (e.g. ``SimClock().now``): plant time 0 is ``now()`` at this call."""
        self._now = now
        self._t0 = now() - self.time

    def sync(self) -> None:
        """Advance to the last substep boundary not after the attached clock's now (if any)."""
        if self._now is not None:
            target = math.floor((self._now() - self._t0) / self._h + 1e-9)
            if target > self._steps:
                self._run(target - self._steps)

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds; ConfigError unless dt is a whole number (>= 0) of substeps."""
        n = round(dt / self._h)
        if not math.isfinite(dt) or n < 0 or abs(n * self._h - dt) > 1e-9 * max(1.0, dt):
            raise ConfigError(f"step dt = {dt!r} s", key="dt", value=dt,
                              expected=f"a whole number of substeps of {self._h} s")
        self._run(n)

    def _run(self, n: int) -> None:
        for _ in range(n):
            self._substep()
        self._steps += n

    def _substep(self) -> None:
        model, h, q, v = self._model, self._h, self._q, self._v
        damping = np.zeros(model.nv)
        tau = self._tau.copy()
        fi = self._fi
        if fi.size:
            damping[fi] = friction_damping(v[fi], self._fc[fi], self._fv[fi], self._vs[fi])
        si = self._si
        qs = q[si]  # arms and rails come before the object, so their q and v indices agree
        if np.any(qs < self._lo) or np.any(qs > self._hi):
            tau[si] += stop_force(qs, self._lo, self._hi, self._k)
            damping[si] += stop_damping(qs, self._lo, self._hi, self._c)
        model.armature = self._arm0 + h * damping
        tau -= damping * v
        if self._contacts or self._pushed:
            tau += self._contact_forces(q, v)
        if self.grasps.active:
            a = pin.constraintDynamics(model, self._data, q, v, tau, self.grasps.models,
                                       self.grasps.datas, self._prox)
        else:
            a = pin.aba(model, self._data, q, v, tau)
        v += h * a
        self._q = pin.integrate(model, q, h * v)
        for body in self._contacts:
            body.advance(h)

    def _contact_forces(self, q: Vector, v: Vector) -> Vector:
        """Generalised forces of the contact bodies on the object (free-flyer: body frame)."""
        oq, ov = self.cell.object_q, self.cell.object_v
        rot = quat_to_matrix(q[oq + 3], q[oq + 4], q[oq + 5], q[oq + 6])
        p = q[oq:oq + 3]
        pts = p + self._pipe @ rot.T
        v_o, w = rot @ v[ov:ov + 3], rot @ v[ov + 3:ov + 6]
        force, moment = self._push[:3].copy(), self._push[3:].copy()
        for body in self._contacts:
            f, m = body.wrench(pts, p, v_o, w)
            force += f
            moment += m
        out = self._contact_tau
        out[ov:ov + 3], out[ov + 3:ov + 6] = force @ rot, moment @ rot
        return out

    # --- inputs -------------------------------------------------------------------------

    def set_joint_torques(self, arm: int, tau: Sequence[float] | Vector) -> None:
        """Motor torques of arm ``arm`` (joint side, N·m), clamped to its saturation.

        ControlError (and the previous torques stay) unless ``tau`` is ``dof`` finite numbers.
        """
        layout = self.cell.arms[arm]
        t = np.asarray(tau, dtype=np.float64)
        if t.shape != (layout.dof,) or not np.all(np.isfinite(t)):
            raise ControlError(f"{layout.name} torques must be {layout.dof} finite numbers, "
                               f"got {tau!r}")
        lim = self._limits[arm]
        self._tau[layout.v_slice] = np.clip(t, -lim, lim)

    def set_rail_force(self, arm: int, force: float) -> None:
        """Motor force on arm ``arm``'s sled, N, clamped to its limit; ControlError if bad."""
        layout = self.cell.arms[arm]
        if not layout.has_rail:
            raise ControlError(f"arm {layout.name} has no rail")
        f = float(force)
        if not math.isfinite(f):
            raise ControlError(f"{layout.name} rail force must be finite, got {force!r}")
        lim = self._rail_limit[arm]
        self._tau[layout.rail_v] = min(max(f, -lim), lim)

    def apply_object_wrench(self, force: Sequence[float], moment: Sequence[float]) -> None:
        """An external wrench on the object from now on ({S}: force N, moment N·m about the
        {O} origin), e.g. a push in a test; zeros remove it. ControlError if not finite."""
        w = np.concatenate([np.asarray(force, dtype=np.float64),
                            np.asarray(moment, dtype=np.float64)])
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise ControlError(f"object wrench must be 3 + 3 finite numbers, got {force!r}, "
                               f"{moment!r}")
        if self.cell.planar:
            raise ControlError("object wrenches need the 3-D cell")
        self._push = w
        self._pushed = bool(np.any(w != 0.0))

    def grasp(self, arm: int) -> None:
        """Close hand ``arm`` on the object (DeviceError if it is out of reach)."""
        self.grasps.engage(arm, self._q)

    def release(self, arm: int) -> None:
        """Open hand ``arm``."""
        self.grasps.release(arm, self._q, self._v)

    # --- sensors (what the devices measure) ----------------------------------------------

    def joint_positions(self, arm: int) -> Vector:
        """Joint angles as the encoders see them before quantisation (true + offset), rad."""
        out: Vector = self._q[self.cell.arms[arm].q_slice] + self._encoder_offset[arm]
        return out

    def joint_velocities(self, arm: int) -> Vector:
        """Joint velocities, rad/s."""
        return self._v[self.cell.arms[arm].v_slice].copy()

    def rail_position(self, arm: int) -> float:
        """Sled position from the home index mark, m (d of (3.3)/(3.4))."""
        return float(self._q[self.cell.arms[arm].rail_q])

    def rail_velocity(self, arm: int) -> float:
        """Sled velocity, m/s."""
        return float(self._v[self.cell.arms[arm].rail_v])

    # --- ground truth -------------------------------------------------------------------

    @property
    def q(self) -> Vector:
        """Full configuration (copy): arms, rails, object (see assembly)."""
        return self._q.copy()

    @property
    def v(self) -> Vector:
        """Full velocity (copy)."""
        return self._v.copy()

    def set_state(self, q: Vector, v: Vector) -> None:
        """Overwrite the state (tests, scenario set-up); shapes must match the model."""
        if q.shape != (self._model.nq,) or v.shape != (self._model.nv,):
            raise ConfigError("state shape", key="state", value=(q.shape, v.shape),
                              expected=f"q ({self._model.nq},), v ({self._model.nv},)")
        self._q, self._v = q.astype(np.float64).copy(), v.astype(np.float64).copy()

    def true_joint_positions(self, arm: int) -> Vector:
        """The true joint angles, rad (no encoder offset)."""
        return self._q[self.cell.arms[arm].q_slice].copy()

    def energy(self) -> float:
        """Kinetic + potential energy of the cell, J: links, rotors, gravity and the hard-stop
        springs (contact springs are not included)."""
        model, data = self._model, self._data
        kin = pin.computeKineticEnergy(model, data, self._q, self._v)
        pot = pin.computePotentialEnergy(model, data, self._q)
        qs = self._q[self._si]
        over = np.maximum(self._lo - qs, 0.0) + np.maximum(qs - self._hi, 0.0)
        stops = 0.5 * float(self._k @ (over * over))
        return float(kin + pot + stops + 0.5 * self._arm0 @ (self._v * self._v))

    def truth(self) -> PlantTruth:
        """A snapshot of the ground truth now (object pose, contacts, grasp forces)."""
        pin.forwardKinematics(self._model, self._data, self._q, self._v)
        oid = self.cell.object_joint
        o_m_o = self._data.oMi[oid]
        vel = pin.getVelocity(self._model, self._data, oid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        frames: list[Vector | None] = []
        wrenches: list[Vector] = []
        for i in range(len(self.cell.arms)):
            frame = self.grasps.hand_frame(i)
            local = self.grasps.hand_wrench_local(i)
            if frame is None:
                frames.append(None)
                wrenches.append(np.zeros(6))
            else:
                r = frame.rotation
                frames.append(frame.translation.copy())
                wrenches.append(np.concatenate([r @ local[:3], r @ local[3:]]))
        internal, squeeze = internal_wrench(o_m_o.translation, frames, wrenches)
        reports = tuple(body.report for body in self._contacts)
        cf = sum((r.force for r in reports), np.zeros(3))
        cm = sum((r.moment for r in reports), np.zeros(3))
        return PlantTruth(
            time=self.time, object_pose=o_m_o.homogeneous.copy(),
            object_twist=np.concatenate([vel.linear, vel.angular]),
            contact_wrench=np.concatenate([cf, cm]), contacts=reports,
            grasp_wrenches=tuple(wrenches),
            grasp_engaged=tuple(self.grasps.engaged(i) for i in range(len(self.cell.arms))),
            stand_holds=self.grasps.stand_holds, internal_wrench=internal,
            squeeze_force=squeeze, constraint_drift=self.grasps.drift(),
        )
