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

from controller import fastmath
from emulators.plant.assembly import ArmLayout, CellModel
from emulators.plant.config import ArmSetup, PlantConfig
from emulators.plant.contact import Bar, Corner
from emulators.plant.geometry import AXES, quat_to_matrix
from emulators.plant.grasp import GraspSet
from emulators.plant.reality import contact_bodies, dof_tables, initial_q
from emulators.plant.truth import PlantTruth, TruthSample, internal_forces, internal_wrench
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]
_max = np.maximum.reduce


def _quat_column(qx: float, qy: float, qz: float, qw: float, k: int) -> tuple[float, float, float]:
    """Column ``k`` of the rotation matrix of a unit quaternion (x, y, z, w), plain floats."""
    if k == 0:
        return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy))
    if k == 1:
        return (2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx))
    return (2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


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
        self._tau_work, self._damping = np.zeros(nv), np.zeros(nv)
        self._dv, self._dq = np.zeros(nv), np.zeros(nv)
        self._steps = 0
        self._now: Callable[[], float] | None = None
        self._t0 = 0.0
        self._synced_at = math.nan  # the clock's time of the last sync
        self._prox = pin.ProximalSettings(1e-12, 1e-9, 3)
        t = dof_tables(cell, self._setups, self._rng)
        self._tables = t
        # flat attributes: read every substep
        self._fi, self._fc_f, self._fv_f = t.friction_ix, t.coulomb, t.viscous
        self._vs_f, self._has_friction = t.stiction, bool(t.coulomb.size)
        self._fc_over_vs = t.coulomb / t.stiction
        self._si, self._lo, self._hi = t.stop_ix, t.lower, t.upper
        self._k, self._c = t.stiffness, t.damping
        self._arm0 = t.rotor
        self._model.armature = t.rotor
        self._q = initial_q(cell, self._setups, cfg.grasp.stand_pose)
        self._v = np.zeros(nv)
        self._contacts = contact_bodies(cfg, cell.planar, self._rng)
        self._contact_tau = np.zeros(nv)
        self._contact_clear = True  # _contact_tau is zeros
        obj = cfg.object
        self._pipe_span = (obj.center - obj.length / 2, obj.center + obj.length / 2)
        self._oq, self._ov, self._axis = cell.object_q, cell.object_v, AXES[obj.axis]
        # buffers of the substep (see _substep), made once
        self._fi_view = isinstance(self._fi, slice)  # damping[fi] is a view to write into
        self._fric_x = np.zeros(np.zeros(nv)[self._fi].size)
        self._arm_work = np.zeros(nv)
        lo, hi = np.broadcast_arrays(np.asarray(t.lower, dtype=np.float64),
                                     np.asarray(t.upper, dtype=np.float64))
        #: [-q; q] - [-lo; hi] = [lo - q; q - hi] exactly (x - y is -(y - x), zeros included)
        self._stop_sign = np.array([[-1.0], [1.0]])
        self._stop_ref = np.stack([-lo, hi])
        self._stop_buf = np.zeros(self._stop_ref.shape)
        self._push = np.zeros(6)
        self._pushed = False
        self.grasps = GraspSet(cell, self._model, self._data, cfg.grasp, cfg.object.grasps)
        if cfg.grasp.stand:
            self.grasps.hold_on_stand(self._q)

    def _arm(self, arm: int) -> ArmLayout:
        """The layout of arm ``arm`` (0 = left, 1 = right); ConfigError for another index."""
        if not (isinstance(arm, int) and 0 <= arm < len(self.cell.arms)):
            raise ConfigError(f"arm = {arm!r}", key="arm", value=arm,
                              expected=f"an arm index 0..{len(self.cell.arms) - 1}")
        return self.cell.arms[arm]

    # --- time ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Plant time, s (``steps * substep``)."""
        return self._steps * self._h

    @property
    def substep(self) -> float:
        return self._h

    def attach_clock(self, now: Callable[[], float]) -> None:
        """Follow ``now()`` (e.g. ``SimClock().now``) from here on: the plant's time goes on
        from where it is, offset to the clock's."""
        self._now = now
        self._t0 = now() - self.time
        self._synced_at = math.nan

    def sync(self) -> None:
        """Advance to the last substep boundary not after the attached clock's now (if any)."""
        if self._now is not None:
            now = self._now()
            if now == self._synced_at:  # the ports sync before every call: most find it done
                return
            self._synced_at = now
            target = math.floor((now - self._t0) / self._h + 1e-9)
            if target > self._steps:
                self._run(target - self._steps)

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds; ConfigError unless dt is a whole number (>= 0) of substeps."""
        n = round(dt / self._h) if math.isfinite(dt) else -1
        if n < 0 or abs(n * self._h - dt) > 1e-9 * max(1.0, dt):
            raise ConfigError(f"step dt = {dt!r} s", key="dt", value=dt,
                              expected=f"a whole number of substeps of {self._h} s")
        self._run(n)

    def _run(self, n: int) -> None:
        for _ in range(n):
            self._substep()
        self._steps += n

    def _substep(self) -> None:
        # The same floating-point operations in the same order as the plain form
        #   damping = b_friction(v) (+ b_stops(q)); tau = tau_in - damping·v (+ stops + contacts)
        # on buffers made once (no per-substep allocation but pinocchio's outputs): the results
        # are bit-identical to it, only cheaper.
        model, h, q, v = self._model, self._h, self._q, self._v
        damping, tau = self._damping, self._tau_work
        damping.fill(0.0)
        np.copyto(tau, self._tau)
        if self._has_friction:
            fi = self._fi
            x = np.abs(v[fi], out=self._fric_x)
            x /= self._vs_f
            np.maximum(x, 1e-300, out=x)  # tanh(x)/x -> 1 as x -> 0 (see friction_damping)
            b = np.tanh(x, out=damping[fi]) if self._fi_view else np.tanh(x)  # a view: in place
            b /= x
            b *= self._fc_over_vs
            b += self._fv_f
            if not self._fi_view:
                damping[fi] = b
        si = self._si
        qs = q[si]  # arms and rails come before the object, so their q and v indices agree
        # one pass for both sides: rows lo - q, q - hi; > 0 exactly when q < lo, q > hi;
        # maximum.reduce is .max()'s C call, without its wrapper
        out = np.multiply(self._stop_sign, qs, out=self._stop_buf)
        np.subtract(out, self._stop_ref, out=out)
        if _max(out, axis=None) > 0.0:
            below, above = out
            tau[si] += self._k * (np.maximum(below, 0.0) - np.maximum(above, 0.0))
            damping[si] += np.where((below > 0.0) | (above > 0.0), self._c, 0.0)
        arm = np.multiply(damping, h, out=self._arm_work)  # arm0 + h·damping (+, * commute)
        arm += self._arm0
        model.armature = arm
        damping *= v
        tau -= damping
        if self._contacts or self._pushed:
            tau += self._contact_forces(q, v)
        if self.grasps.active:
            a = pin.constraintDynamics(model, self._data, q, v, tau, self.grasps.models,
                                       self.grasps.datas, self._prox)
        else:
            a = pin.aba(model, self._data, q, v, tau)
        np.multiply(a, h, out=self._dv)  # a may be pinocchio's own buffer: leave it alone
        v += self._dv
        np.multiply(v, h, out=self._dq)
        self._q = pin.integrate(model, q, self._dq)
        for body in self._contacts:
            body.advance(h)

    def _contact_forces(self, q: Vector, v: Vector) -> Vector:
        """Generalised forces of the contact bodies and the external push on the object
        (free-flyer: force and moment in the body frame)."""
        oq, ov = self._oq, self._ov
        x, y, z, qx, qy, qz, qw = q[oq:oq + 7].tolist()
        ax, ay, az = _quat_column(qx, qy, qz, qw, self._axis)
        a0, a1 = self._pipe_span
        e0 = (x + a0 * ax, y + a0 * ay, z + a0 * az)
        e1 = (x + a1 * ax, y + a1 * ay, z + a1 * az)
        touching = []
        for body in self._contacts:
            if body.near(e0, e1):
                touching.append(body)
            else:
                body.clear()
        out = self._contact_tau
        if not touching and not self._pushed:
            if not self._contact_clear:
                out[ov:ov + 6] = 0.0
                self._contact_clear = True
            return out
        self._contact_clear = False
        rot = quat_to_matrix(qx, qy, qz, qw)
        p = q[oq:oq + 3]
        v_o, w = rot @ v[ov:ov + 3], rot @ v[ov + 3:ov + 6]
        force, moment = self._push[:3], self._push[3:]  # read only: each sum is a new array
        for body in touching:
            f, m = body.wrench(rot, p, v_o, w)
            force = force + f
            moment = moment + m
        out[ov:ov + 3], out[ov + 3:ov + 6] = force @ rot, moment @ rot
        return out

    # --- inputs -------------------------------------------------------------------------

    def set_joint_torques(self, arm: int, tau: Sequence[float] | Vector) -> None:
        """Motor torques of arm ``arm`` (joint side, N·m), clamped to its saturation.

        ControlError (and the previous torques stay) unless ``tau`` is ``dof`` finite numbers.
        """
        layout = self._arm(arm)
        t = np.asarray(tau, dtype=np.float64)
        if t.shape != (layout.dof,) or not np.logical_and.reduce(np.isfinite(t)):  # .all()'s C call
            raise ControlError(f"{layout.name} torques must be {layout.dof} finite numbers, "
                               f"got {tau!r}")
        lim = self._tables.torque_limits[arm]
        self._tau[layout.v_slice] = fastmath.clip(t, -lim, lim)  # np.clip's ufunc, without its wrappers

    def set_rail_force(self, arm: int, force: float) -> None:
        """Motor force on arm ``arm``'s sled, N, clamped to its limit; ControlError if bad."""
        layout = self._arm(arm)
        if not layout.has_rail:
            raise ControlError(f"arm {layout.name} has no rail")
        f = float(force)
        if not math.isfinite(f):
            raise ControlError(f"{layout.name} rail force must be finite, got {force!r}")
        lim = self._tables.rail_limits[arm]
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
        self._arm(arm)
        self.grasps.engage(arm, self._q)

    def release(self, arm: int) -> None:
        """Open hand ``arm``."""
        self._arm(arm)
        self.grasps.release(arm, self._q, self._v)

    # --- sensors (what the devices measure) ----------------------------------------------

    def joint_positions(self, arm: int) -> Vector:
        """Joint angles as the encoders see them before quantisation (true + offset), rad."""
        out: Vector = self._q[self._arm(arm).q_slice] + self._tables.encoder_offsets[arm]
        return out

    def joint_velocities(self, arm: int) -> Vector:
        """Joint velocities, rad/s."""
        return self._v[self._arm(arm).v_slice].copy()

    def rail_position(self, arm: int) -> float:
        """Sled position from the home index mark, m (d of (3.3)/(3.4))."""
        return float(self._q[self._arm(arm).rail_q])

    def rail_velocity(self, arm: int) -> float:
        """Sled velocity, m/s."""
        return float(self._v[self._arm(arm).rail_v])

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

    def hold_arm(self, arm: int, q: Sequence[float] | Vector) -> None:
        """Put arm ``arm``'s joints at ``q`` (true angles, rad) and at rest, in place: the same
        state as ``set_state`` with that arm's slices changed, without copying the rest."""
        layout = self._arm(arm)
        self._q[layout.q_slice] = q
        self._v[layout.v_slice] = 0.0

    def true_joint_positions(self, arm: int) -> Vector:
        """The true joint angles, rad (no encoder offset)."""
        return self._q[self._arm(arm).q_slice].copy()

    @property
    def contact_bodies(self) -> tuple[Corner | Bar, ...]:
        """The environment as it really is (e.g. the corner's drawn pose: ``origin``,
        ``rotation``), in configuration order: corner, bar."""
        return tuple(self._contacts)

    def tool_pose(self, arm: int) -> Matrix:
        """True pose of arm ``arm``'s tool frame in {S}, 4x4."""
        layout = self._arm(arm)
        pin.forwardKinematics(self._model, self._data, self._q)
        out: Matrix = (self._data.oMi[layout.tool_joint] * layout.tool_placement).homogeneous
        return out

    def tool_wrench(self, arm: int) -> Vector:
        """Wrench of the object on hand ``arm`` (what a wrist F/T sensor would add to the hand's
        own load), in the tool frame: force N, moment N·m about the tool origin; zeros while
        the hand is open. From the last substep's grasp constraint."""
        self._arm(arm)
        frame = self.grasps.hand_frame(arm) if self.grasps.engaged(arm) else None
        if frame is None:
            return np.zeros(6)
        pin.forwardKinematics(self._model, self._data, self._q)
        local = self.grasps.hand_wrench_local(arm)
        # the constraint frame on the object and the tool frame coincide up to the drift
        tool = self._data.oMi[self._arm(arm).tool_joint] * self._arm(arm).tool_placement
        rel = tool.actInv(frame).rotation
        return -np.concatenate([rel @ local[:3], rel @ local[3:]])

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

    def truth_sample(self) -> TruthSample:
        """The part of :meth:`truth` a telemetry record needs (object pose, contact wrench,
        internal wrench, contact reports), computed the same way -- the same numbers -- without
        the twist, drift, squeeze force and snapshot it does not need, and with the hands'
        wrenches written into one vector: cheap enough for every control cycle."""
        pin.forwardKinematics(self._model, self._data, self._q)
        o_m_o = self._data.oMi[self.cell.object_joint]
        reports = tuple(body.report for body in self._contacts)
        cf, cm = np.zeros(3), np.zeros(3)
        for r in reports:  # sum(..., np.zeros(3)): the same additions in the same order
            cf = cf + r.force
            cm = cm + r.moment
        grasps = self.grasps
        internal: Vector
        if grasps.engaged(0) and grasps.engaged(1) and len(self.cell.arms) == 2:
            f = np.empty(12)
            points = []
            for i in range(2):
                frame = grasps.hand_frame_on(i, o_m_o)  # hand_frame: the same product, no copy
                assert frame is not None
                local = grasps.hand_wrench_local(i)
                r = frame.rotation
                f[6 * i:6 * i + 3], f[6 * i + 3:6 * i + 6] = r @ local[:3], r @ local[3:]
                points.append(frame.translation)
            internal = internal_forces(o_m_o.translation, points[0], points[1], f)
        else:  # what internal_wrench gives unless both hands hold
            internal = np.zeros(6 * len(self.cell.arms))
        return TruthSample(self.time, o_m_o.homogeneous.copy(), np.concatenate([cf, cm]), internal, reports)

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
