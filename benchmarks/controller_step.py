"""Time one full per-arm control step, as the 2 ms loop runs it.

One step: quantised joint and rail counts -> Kalman velocity filter (B.2, the lean path) ->
ArmState -> trajectory sample -> ``controller.law.compute`` (FK, Jacobian, own-chain object
estimate and consensus with the peer's, errors, time-varying stiffness, object law, W⁺ split,
frames, Jacobian with the rail column, RNE, nullspace projection, joint-limit and rail springs,
rail force -> position). The arm moves along a slow joint-space sine so every step is new.

Prints the figures of each part, then ``median_us=…`` and, last, ``p99_us=…`` of the full step.

    PYTHONPATH=. python benchmarks/controller_step.py [--steps 20000] [--no-gc] [--solo]
        [--hessian] [--manip]
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import time

import numpy as np

from controller import frames, presets
from controller.grasp import Grasp
from controller.kalman import KalmanParams, from_counts, initial_state, kalman_step
from controller.law import ArmState, CellArm, Gains, compute, estimate_object
from controller.model import wam7
from controller.nullspace import NullspaceGains
from controller.object_model import ObjectParams
from controller.rail import Side, station_base
from controller.trajectory import CartesianTrajectory, PiecewiseQuintic, Waypoint
from wamcell import wam_data

DT = 0.002
Q0 = np.array([0.1, -0.3, 0.05, 2.6, 0.1, -0.75, 0.2])
D0 = 1.8728


def build() -> tuple[CellArm, CellArm, Gains, CartesianTrajectory, KalmanParams]:
    """A symmetric two-arm cell with experiment 1's object and gains."""
    wam = wam7()
    t_left = station_base(Side.LEFT, D0) @ wam.fk(Q0)
    t_right = station_base(Side.RIGHT, D0) @ wam.fk(Q0)
    t_so = frames.transform(np.eye(3), [0.0, 0.0, t_left[2, 3]])
    grasp = Grasp((frames.inverse(t_so) @ t_left, frames.inverse(t_so) @ t_right))
    obj: ObjectParams = presets.EXPERIMENT_1_OBJECT
    left = CellArm(Side.LEFT, 0, grasp, obj, wam)
    right = CellArm(Side.RIGHT, 1, grasp, obj, wam7())
    gains = Gains(presets.EXPERIMENT_1_STIFFNESS, presets.EXPERIMENT_1_KV,
                  rail_stiffness=presets.EXPERIMENT_1_RAIL_STIFFNESS)
    start = np.r_[t_so[:3, 3], 0.0, 0.0, 0.0]
    traj = CartesianTrajectory(PiecewiseQuintic.through(
        start, [Waypoint(start + np.array([0.0, 0.1, 0.05, 0.0, 0.0, 0.1]), 20.0)]))
    # joints behind their drive ratios resolve ~1e-4 rad per count; the rail 1/167954 m
    quantum = np.r_[1 / wam_data.RAIL_COUNTS_PER_M, np.full(7, 2 * np.pi / 4096 / 20.0)]
    kalman = KalmanParams(DT, quantum, np.r_[0.5, np.full(7, 5.0)])
    return left, right, gains, traj, kalman


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--no-gc", action="store_true", help="disable the garbage collector")
    parser.add_argument("--hessian", action="store_true", help="time with the B.4 q̈ option")
    parser.add_argument("--manip", action="store_true", help="time with the manipulability objective")
    parser.add_argument("--solo", action="store_true", help="own chain only (no consensus)")
    args = parser.parse_args(argv)
    if args.steps < 10000:
        parser.error("--steps must be >= 10000")
    left, right, gains, traj, kalman = build()
    if args.hessian:
        gains = dataclasses.replace(gains, hessian_qdd=True)
    if args.manip:
        gains = dataclasses.replace(gains, nullspace=NullspaceGains(k_manip=1.0))
    state = initial_state(kalman, np.r_[D0, Q0])
    peer = None if args.solo else estimate_object(ArmState(Q0, np.zeros(7), D0), right)
    warmup = 1000
    n = args.steps + warmup
    t_s = np.arange(n) * DT
    wave = 0.05 * np.sin(2 * np.pi * 0.2 * t_s)[:, None] * np.linspace(1.0, 0.3, 8)[None, :]
    truth = np.r_[D0, Q0][None, :] + wave
    counts = np.round(truth / kalman.quantum)  # what the pucks and the Galil report
    full = np.empty(n)
    kf = np.empty(n)
    gc.collect()
    if args.no_gc:
        gc.disable()
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        state = kalman_step(kalman, state, from_counts(kalman, counts[k]))
        t1 = clock()
        arm_state = ArmState(state.pos[1:], state.vel[1:], float(state.pos[0]),
                             float(state.vel[0]))
        cmd = compute(arm_state, traj.sample(k * DT), gains, left, peer)
        t2 = clock()
        full[k] = (t2 - t0) / 1000.0
        kf[k] = (t1 - t0) / 1000.0
    gc.enable()
    if not np.all(np.isfinite(cmd.tau)):
        raise SystemExit("benchmark produced non-finite torques")
    full, kf = full[warmup:], kf[warmup:]
    print(f"steps={args.steps}")
    print(f"kalman_median_us={np.median(kf):.1f}")
    print(f"law_median_us={np.median(full - kf):.1f}")
    print(f"p999_us={np.percentile(full, 99.9):.1f}")
    print(f"max_us={full.max():.1f}")
    print(f"median_us={np.median(full):.1f}")
    print(f"p99_us={np.percentile(full, 99):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
