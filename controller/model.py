"""The WAM on pinocchio, built programmatically from ``wamcell.wam_data``.

Frames: the pinocchio world frame is the WAM base frame {B} (DH frame 0, thesis Figure 3.4);
gravity acts along -z of it. Standard DH (2.20) puts joint i on the z axis of DH frame i-1, so
pinocchio joint i sits at DH frame i-1 and its body (link i) carries DH frame i at the fixed
placement ``Tz(d_i) Tx(a_i) Rx(alpha_i)``; the Appendix C inertias, given in DH frame i, are
moved into the pinocchio joint frame with that placement. The tool frame {T} is the operational
frame ``"tool"`` on link 7 (Table 3.1, row T).

With ``rail=True`` a prismatic joint along the x axis of its parent frame comes first (thesis
2.3.4: the RTU moves along x of the base frame), so the model has 8 DOF ordered
``[rail, q1..q7]``; the root placement (e.g. (3.3)/(3.4) at d = 0) says where the rail lies.

Units: m, rad, kg, N, N·m. All joint vectors are numpy float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wamcell import wam_data
from wamcell.errors import ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

TOOL_FRAME = "tool"


def dh_transform(row: wam_data.DHRow, theta: float) -> Matrix:
    """The homogeneous transform of one DH row (2.20) at joint angle ``theta`` (rad), (4, 4)."""
    th = theta + row.theta_offset
    ct, st = np.cos(th), np.sin(th)
    ca, sa = np.cos(row.alpha), np.sin(row.alpha)
    return np.array([
        [ct, -st * ca, st * sa, row.a * ct],
        [st, ct * ca, -ct * sa, row.a * st],
        [0.0, sa, ca, row.d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def dh_fixed_part(row: wam_data.DHRow) -> pin.SE3:
    """``Tz(d) Tx(a) Rx(alpha)``: the part of (2.20) that does not depend on the joint angle."""
    return pin.SE3(dh_transform(wam_data.DHRow(row.a, row.alpha, row.d), 0.0))


def link_inertia(link: wam_data.LinkInertia) -> pin.Inertia:
    """A pinocchio inertia (about the link frame origin) from Appendix C data."""
    return pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia))


def build_wam_pin_model(
    hand: bool = True,
    rail: bool = False,
    *,
    root_placement: pin.SE3 | None = None,
    sled_mass: float = 0.0,
    prefix: str = "",
    links: str = wam_data.DEFAULT_LINK_SET,
) -> pin.Model:
    """Build the WAM (optionally on its rail) as a :class:`pinocchio.Model`.

    hand: add the Barrett Hand point mass (Appendix C.1) to link 7.
    rail: put a prismatic joint along x of the root frame before joint 1 (8 DOF, ``[d, q1..q7]``,
        d in m). Its limits are the usable track [0, ``RAIL_TRACK_LENGTH``].
    root_placement: where the first joint sits in the model's world frame (identity: the world
        is the base frame {B}, or the rail's d = 0 base frame when ``rail``).
    sled_mass: mass of the rail carriage moving with d, kg (the thesis does not give it).
    prefix: prepended to every joint, body and frame name (to assemble two arms in one world).
    links: which link inertial data (``wam_data.LINK_SETS``: Barrett's 2008 set by default, or
        the thesis's Appendix C.1).
    Frames: ``prefix + "tool"`` (the tool frame {T}) and ``prefix + "link{i}"`` (DH frame i).
    """
    model = pin.Model()
    model.name = f"{prefix}wam7"
    parent = 0
    placement = root_placement if root_placement is not None else pin.SE3.Identity()
    if rail:
        parent = model.addJoint(parent, pin.JointModelPX(), placement, f"{prefix}rail",
                                np.array([1e4]), np.array([1e6]),
                                np.array([0.0]), np.array([wam_data.RAIL_TRACK_LENGTH]))
        sled = pin.Inertia(sled_mass, np.zeros(3), np.eye(3) * 1e-3 * sled_mass)
        model.appendBodyToJoint(parent, sled, pin.SE3.Identity())
        placement = pin.SE3.Identity()
    for i, (row, link, lim) in enumerate(
        zip(wam_data.DH_TABLE, wam_data.link_set(links), wam_data.JOINT_LIMITS, strict=True), start=1
    ):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"{prefix}j{i}",
                             np.array([1e3]), np.array([10.0]),
                             np.array([lim.lower]), np.array([lim.upper]))
        x_link = dh_fixed_part(row)
        inertia = x_link.act(link_inertia(link))
        if i == wam_data.WAM_DOF and hand:
            inertia = inertia + x_link.act(link_inertia(wam_data.HAND))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame(f"{prefix}link{i}", jid, 0, x_link, pin.FrameType.OP_FRAME))
        parent, placement = jid, x_link
    tool = placement * dh_fixed_part(wam_data.TOOL_DH)
    model.addFrame(pin.Frame(f"{prefix}{TOOL_FRAME}", parent, 0, tool, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -wam_data.GRAVITY, 0.0, 0.0, 0.0]))
    return model


def _check_vec(name: str, v: npt.ArrayLike, n: int) -> Vector:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise ControlError(f"{name} must have shape ({n},), got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class WamModel:
    """The 7-DOF WAM model (base frame {B}) with its pinocchio workspace.

    Results are fresh arrays; the pinocchio ``data`` is a scratch buffer owned by this object
    (one instance per thread of control).
    """

    pin_model: pin.Model
    pin_data: pin.Data
    tool_frame_id: int

    @property
    def nq(self) -> int:
        """Number of joints (7)."""
        return int(self.pin_model.nq)

    def fk(self, q: npt.ArrayLike) -> Matrix:
        """Tool pose ^B_T T in the base frame (3.1), (4, 4)."""
        qv = _check_vec("q", q, self.nq)
        pin.framesForwardKinematics(self.pin_model, self.pin_data, qv)
        return np.array(self.pin_data.oMf[self.tool_frame_id].homogeneous)

    def jacobian(self, q: npt.ArrayLike) -> Matrix:
        """Geometric Jacobian of the tool frame origin, axes of the base frame, (6, 7).

        Rows: linear velocity (m/s) first, then angular velocity (rad/s), per rad/s of q̇.
        """
        qv = _check_vec("q", q, self.pin_model.nq)
        # pinocchio returns the Jacobian by value: a fresh C-ordered array, no copy needed
        j: Matrix = pin.computeFrameJacobian(
            self.pin_model, self.pin_data, qv, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return j

    def rnea(self, q: npt.ArrayLike, qd: npt.ArrayLike, qdd: npt.ArrayLike) -> Vector:
        """Inverse dynamics (2.33): joint torques, N·m, (7,), gravity along -z of the base."""
        return np.array(pin.rnea(self.pin_model, self.pin_data, _check_vec("q", q, self.nq),
                                 _check_vec("qd", qd, self.nq), _check_vec("qdd", qdd, self.nq)))

    def mass(self, q: npt.ArrayLike) -> Matrix:
        """Joint-space inertia matrix M(q) of (2.17), kg·m², symmetric (7, 7)."""
        m = pin.crba(self.pin_model, self.pin_data, _check_vec("q", q, self.nq))
        return np.array(np.triu(m) + np.triu(m, 1).T)

    def gravity(self, q: npt.ArrayLike) -> Vector:
        """Gravity torques G(q) of (2.17), N·m, (7,)."""
        return np.array(pin.computeGeneralizedGravity(self.pin_model, self.pin_data,
                                                      _check_vec("q", q, self.nq)))


def wam7(hand: bool = True) -> WamModel:
    """The 7-DOF WAM in its base frame, with the Barrett Hand on link 7 unless ``hand=False``."""
    model = build_wam_pin_model(hand=hand)
    return WamModel(model, model.createData(), model.getFrameId(TOOL_FRAME))
