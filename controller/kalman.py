"""Per-channel discrete Kalman velocity filter (thesis 3.1.2 and B.2) on quantised positions.

Model per channel (B.9)/(B.10): state [x, ẋ], ẍ = w (white noise of spectral density q),
measurement y = x + ν, where ν is the encoder's quantisation. Discretised at the sample time
Δt: A = [[1, Δt], [0, 1]] (B.14) and the exact white-noise-acceleration covariance
Q_d = q [[Δt³/3, Δt²/2], [Δt²/2, Δt]].

Deviations from the printed B.2, all errata: the quantisation noise is a variance, Δ²/12 for a
uniform quantiser of step Δ (the thesis prints "covariance ⅓ Δθ", not even in rad²); (B.12)
multiplies by [0; 1] where the measurement matrix Hᵀ = [1; 0] belongs; (B.15)'s
``Δt Q [0;1][1 0]`` is not symmetric (the first-order form is Δt Q [0;1][0 1], the exact one the
Q_d above, used here).

Channels are independent, so this is one filter per joint (or per motor: the motor angles have
the uniform quantum 2π/4096 and θ_J = D θ_M (A.4) is linear, so filtering motors and mapping the
estimates through D is equally valid). Two implementations: :class:`FilterpyReference` runs one
``filterpy.kalman.KalmanFilter`` per channel; :func:`kalman_step` is the lean vectorised path the
2 ms loop uses (filterpy costs tens of µs per channel and cycle). The tests hold them equal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from wamcell.errors import ConfigError

Vector = npt.NDArray[np.float64]

#: initial velocity variance, (unit/s)² — large: the first samples decide
INITIAL_VELOCITY_VARIANCE = 1.0


@dataclass(frozen=True, eq=False)
class KalmanParams:
    """dt: sample time, s. quantum: position step per count, per channel (rad or m).
    accel_psd: spectral density q of the driving acceleration noise, per channel (unit²/s³).
    Derived: r (measurement variance Δ²/12) and the process covariance entries q00, q01, q11."""

    dt: float
    quantum: Vector
    accel_psd: Vector
    r: Vector = field(init=False, repr=False)
    q00: Vector = field(init=False, repr=False)
    q01: Vector = field(init=False, repr=False)
    q11: Vector = field(init=False, repr=False)

    def __post_init__(self) -> None:
        quantum = np.array(self.quantum, dtype=np.float64).reshape(-1)
        psd = np.broadcast_to(np.array(self.accel_psd, dtype=np.float64), quantum.shape).copy()
        if not self.dt > 0 or np.any(quantum <= 0) or np.any(psd <= 0):
            raise ConfigError("Kalman filter needs dt > 0, quanta > 0 and accel_psd > 0",
                              key="kalman", value=(self.dt, self.quantum, self.accel_psd),
                              expected="> 0")
        dt = self.dt
        for name, value in (("quantum", quantum), ("accel_psd", psd), ("r", quantum**2 / 12.0),
                            ("q00", psd * dt**3 / 3.0), ("q01", psd * dt**2 / 2.0),
                            ("q11", psd * dt)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def channels(self) -> int:
        """Number of channels."""
        return int(self.quantum.shape[0])


@dataclass(frozen=True, eq=False)
class KalmanState:
    """Estimates and covariance per channel: pos, vel and the entries p00, p01, p11 of P."""

    pos: Vector
    vel: Vector
    p00: Vector
    p01: Vector
    p11: Vector


def initial_state(params: KalmanParams, z0: npt.ArrayLike) -> KalmanState:
    """Start at the first measurement, at rest, with P = diag(Δ²/12, INITIAL_VELOCITY_VARIANCE)."""
    z = np.array(z0, dtype=np.float64).reshape(-1)
    n = params.channels
    if z.shape != (n,):
        raise ConfigError(f"need {n} initial positions", key="kalman.z0", value=z0)
    return KalmanState(z, np.zeros(n), params.r.copy(), np.zeros(n),
                       np.full(n, INITIAL_VELOCITY_VARIANCE))


def kalman_step(params: KalmanParams, state: KalmanState, z: Vector) -> KalmanState:
    """One predict (B.11) + update (B.12)/(B.13) for every channel; z: measured positions, (n,)."""
    dt = params.dt
    pos = state.pos + dt * state.vel
    p01 = state.p01 + dt * state.p11
    p00 = state.p00 + dt * (state.p01 + p01) + params.q00
    p01 = p01 + params.q01
    p11 = state.p11 + params.q11
    inv_s = 1.0 / (p00 + params.r)
    k0 = p00 * inv_s
    k1 = p01 * inv_s
    innov = z - pos
    one_minus = 1.0 - k0
    return KalmanState(pos + k0 * innov, state.vel + k1 * innov, one_minus * p00,
                       one_minus * p01, p11 - k1 * p01)


def quantise(x: npt.ArrayLike, quantum: npt.ArrayLike) -> Vector:
    """What an encoder reports: x rounded to whole counts, in position units."""
    q = np.asarray(quantum, dtype=np.float64)
    return np.asarray(np.round(np.asarray(x, dtype=np.float64) / q) * q)


class FilterpyReference:
    """The same filter as one ``filterpy`` KalmanFilter per channel (reference, not for 2 ms)."""

    def __init__(self, params: KalmanParams, z0: npt.ArrayLike) -> None:
        start = initial_state(params, z0)
        self._filters: list[KalmanFilter] = []
        for i in range(params.channels):
            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.F = np.array([[1.0, params.dt], [0.0, 1.0]])
            kf.H = np.array([[1.0, 0.0]])
            kf.Q = Q_continuous_white_noise(dim=2, dt=params.dt,
                                            spectral_density=float(params.accel_psd[i]))
            kf.R = np.array([[float(params.r[i])]])
            kf.x = np.array([[start.pos[i]], [0.0]])
            kf.P = np.diag([start.p00[i], start.p11[i]])
            self._filters.append(kf)

    def step(self, z: npt.ArrayLike) -> tuple[Vector, Vector]:
        """Predict and update every channel; returns (positions, velocities)."""
        zs = np.asarray(z, dtype=np.float64)
        for kf, zi in zip(self._filters, zs, strict=True):
            kf.predict()
            kf.update(np.array([[zi]]))
        pos = np.array([float(kf.x[0, 0]) for kf in self._filters])
        vel = np.array([float(kf.x[1, 0]) for kf in self._filters])
        return pos, vel

    def covariances(self) -> list[npt.NDArray[np.float64]]:
        """Each channel's 2×2 P."""
        return [np.array(kf.P) for kf in self._filters]
