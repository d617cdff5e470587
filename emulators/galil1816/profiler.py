"""The motion profiler: one servo sample of the reference position RP, pure functions.

Units: counts, counts/s, counts/s², s. Speeds whose magnitude grows change at AC, speeds
whose magnitude shrinks at DC (or SD for a limit stop), never faster (ref §3.3-3.4).

:func:`approach` is the on-line trapezoid used for PA/PR moves, PT position tracking and the
homing moves: the target may change at every sample and the profile re-plans from the present
position and speed -- accelerating, cruising at SP, braking to land on the target, or braking
through a reversal when a new target lies behind (PT "start, continue, reverse or decelerate
to stop so as to reach the newest target", ref §3.4). The braking curve is the discrete one,
so a move lands exactly on its target with a last step no harsher than DC.
"""

from __future__ import annotations

import math

_EPS = 1e-9


def ramp(v: float, v_target: float, acc: float, dec: float, dt: float) -> float:
    """Velocity one sample later, moving ``v`` toward ``v_target`` within AC/DC.

    Through a reversal the speed first falls to 0 at ``dec`` (and stops there this sample).
    """
    if v * v_target < 0:  # opposite directions: brake toward 0 first
        return v - math.copysign(min(dec * dt, abs(v)), v)
    if abs(v_target) > abs(v):
        return v + math.copysign(min(acc * dt, abs(v_target) - abs(v)), v_target)
    return v - math.copysign(min(dec * dt, abs(v) - abs(v_target)), v) if v else 0.0


def braking_speed(distance: float, dec: float, dt: float) -> float:
    """Largest speed from which a discrete deceleration at ``dec`` stops within
    ``distance`` (solves d = v²/2a + v·dt/2, the sum of steps v, v-a·dt, ...)."""
    h = dec * dt / 2
    return -h + math.sqrt(h * h + 2 * dec * abs(distance))


def approach(
    p: float, v: float, target: float, *, vmax: float, acc: float, dec: float, dt: float
) -> tuple[float, float, bool]:
    """One sample toward ``target``; returns (position, velocity, arrived).

    :func:`braking_speed` and :func:`ramp` are written out here, on locals (a PT-tracking
    axis calls this every servo sample): the same floats by the same operations."""
    d = target - p
    dec_step = dec * dt
    if abs(d) <= _EPS and abs(v) <= dec_step + _EPS:
        return target, 0.0, True
    if abs(d) > _EPS:
        h = dec_step / 2  # braking_speed(d, dec, dt)
        v_des = math.copysign(min(vmax, -h + math.sqrt(h * h + 2 * dec * abs(d))), d)
    else:
        v_des = 0.0
    if v * v_des < 0:  # ramp(v, v_des, acc, dec, dt)
        v_new = v - math.copysign(min(dec_step, abs(v)), v)
    elif abs(v_des) > abs(v):
        v_new = v + math.copysign(min(acc * dt, abs(v_des) - abs(v)), v_des)
    else:
        v_new = v - math.copysign(min(dec_step, abs(v) - abs(v_des)), v) if v else 0.0
    step = v_new * dt
    if v_new * d > 0 and abs(step) >= abs(d) - _EPS and abs(v_new) <= dec_step + _EPS:
        # the last step lands on the target; the speed drops to 0 at the next sample
        return target, v_new, False
    return p + step, v_new, False


def jog(p: float, v: float, v_target: float, *, acc: float, dec: float, dt: float) -> tuple[float, float]:
    """One sample of a jog (or a stop, with ``v_target`` 0); returns (position, velocity)."""
    v_new = ramp(v, v_target, acc, dec, dt)
    return p + v_new * dt, v_new
