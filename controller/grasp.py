"""The grasp matrix W (2.10)-(2.13), its right pseudo-inverse W⁺ (2.14)-(2.16) and the modified
grasp matrix of (4.10).

W maps the arms' wrenches at their grasp points, F_cmd = [f_1; μ_1; f_2; μ_2; ...], to the total
wrench on the object at its origin, F_robot = W F_cmd. Everything here is in object-frame axes
(2.3.7): p_i is the grasp point in {O} and the wrenches are expressed in {O}. Because the grasp
is rigid, W and W⁺ are constant and computed once.

Grasp geometry: each arm's tool frame is its grasp frame; ``object_tool[i]`` is ^O_{T_i} T, the
pose of arm i's tool frame in the object frame. The thesis prints these matrices as (4.4)/(4.5)
and (4.8)/(4.9) under the name ^T_O T, but their translation columns are the grasp positions in
the object frame (e.g. (4.8): the left grasp "0.5 m down the pipe in +^O y"), so they are
^O_T T; (2.19) uses the inverse.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from controller import frames
from wamcell.errors import ConfigError, ControlError

Vector = npt.NDArray[np.float64]
Matrix = npt.NDArray[np.float64]

#: (4.10): the moment mask that relays no moment about the object's x axis
NO_X_MOMENT: tuple[float, float, float] = (0.0, 1.0, 1.0)

#: W W^T is treated as singular beyond this condition number
MAX_CONDITION = 1e10


def grasp_matrix(points: list[Vector], moment_masks: list[Vector] | None = None) -> Matrix:
    """(2.11): W = [[I, 0, I, 0, ...], [P_1, S_1, P_2, S_2, ...]], (6, 6n).

    points: grasp positions p_i in the object frame, m. moment_masks: per arm, the diagonal of
    S_i (identity in (2.11); (4.10) puts a 0 at the object-x entry), or None for identity.
    """
    n = len(points)
    masks = moment_masks if moment_masks is not None else [np.ones(3)] * n
    if len(masks) != n or n == 0:
        raise ConfigError("need one moment mask per grasp point", key="grasp.moment_mask",
                          value=len(masks), expected=str(n))
    w = np.zeros((6, 6 * n))
    for i, (p, s) in enumerate(zip(points, masks, strict=True)):
        w[:3, 6 * i:6 * i + 3] = np.eye(3)
        w[3:, 6 * i:6 * i + 3] = frames.skew(p)
        w[3:, 6 * i + 3:6 * i + 6] = np.diag(np.asarray(s, dtype=np.float64))
    return w


def pseudo_inverse(w: Matrix) -> Matrix:
    """(2.16): the right pseudo-inverse W⁺ = Wᵀ (W Wᵀ)⁻¹, (6n, 6).

    Raises ControlError if W loses row rank (e.g. the (4.10) mask on grasps that lie on the
    object's x axis leaves nothing to make an x moment with).
    """
    wwt = w @ w.T
    if not np.linalg.cond(wwt) < MAX_CONDITION:
        raise ControlError("grasp matrix has no full row rank: W W^T is singular")
    return np.asarray(w.T @ np.linalg.inv(wwt))


def _mat4(name: str, t: npt.ArrayLike) -> Matrix:
    m = np.array(t, dtype=np.float64)
    ok = m.shape == (4, 4) and np.allclose(m[3], [0, 0, 0, 1])
    if not ok or not np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-6) \
            or not np.linalg.det(m[:3, :3]) > 0:
        raise ConfigError(f"{name} must be a (4, 4) rigid transform", key=name, value=t,
                          expected="[[R, p], [0, 0, 0, 1]] with R a rotation")
    return m


@dataclass(frozen=True, eq=False)
class Grasp:
    """A rigid multi-arm grasp of one object (constant).

    object_tool: ^O_{T_i} T of every arm (index 0 = left, 1 = right by convention of the cell).
    moment_masks: per arm, None for (2.11) or e.g. ``NO_X_MOMENT`` for (4.10).
    Derived: ``tool_object`` (^{T_i}_O T), ``points`` (p_i), ``w`` (6, 6n), ``w_pinv`` (6n, 6).
    """

    object_tool: tuple[Matrix, ...]
    moment_masks: tuple[tuple[float, float, float] | None, ...] | None = None
    tool_object: tuple[Matrix, ...] = field(init=False, repr=False)
    points: tuple[Vector, ...] = field(init=False, repr=False)
    w: Matrix = field(init=False, repr=False)
    w_pinv: Matrix = field(init=False, repr=False)

    def __post_init__(self) -> None:
        mats = tuple(_mat4(f"grasp.object_tool[{i}]", t) for i, t in enumerate(self.object_tool))
        object.__setattr__(self, "object_tool", mats)
        object.__setattr__(self, "tool_object", tuple(frames.inverse(t) for t in mats))
        object.__setattr__(self, "points", tuple(t[:3, 3].copy() for t in mats))
        masks = None
        if self.moment_masks is not None:
            masks = [np.ones(3) if m is None else np.asarray(m, dtype=np.float64)
                     for m in self.moment_masks]
        w = grasp_matrix(list(self.points), masks)
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "w_pinv", pseudo_inverse(w))
        for a in (w, self.w_pinv, *mats, *self.tool_object, *self.points):
            a.flags.writeable = False

    @property
    def arms(self) -> int:
        """Number of grasping arms."""
        return len(self.object_tool)

    def arm_block(self, i: int) -> Matrix:
        """Rows of W⁺ giving arm i's wrench [f_i; μ_i] from the object wrench, (6, 6)."""
        if not 0 <= i < self.arms:
            raise ControlError(f"arm index {i} outside 0..{self.arms - 1}")
        return np.array(self.w_pinv[6 * i:6 * i + 6])

    def split(self, object_wrench: Vector) -> Vector:
        """(2.14): F_cmd = W⁺ F_robot (object-frame axes), (6n,)."""
        return np.asarray(self.w_pinv @ object_wrench)
