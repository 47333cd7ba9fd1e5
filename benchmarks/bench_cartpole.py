"""Cart-pole at Table II (N = 440): compute time per NVC control update and its parts.

Prints a table of medians measured in one run (this machine is noisy: quote ratios from
one run). Run: ``python benchmarks/bench_cartpole.py [--steps 600] [--repeats 200]``.
``nvc-pin bench cartpole`` compares the whole update with iLQR and Crocoddyl.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform

import numpy as np
import pinocchio as pin

from nvc_pin.bench import median_ms
from nvc_pin.cartpole import CartPoleParams, cartpole_nvc, initial_state
from nvc_pin.simulate import simulate


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=600, help="closed-loop control steps timed (from theta0 = pi)")
    ap.add_argument("--repeats", type=int, default=200, help="repeats of each part")
    args = ap.parse_args()
    params = CartPoleParams()
    ctl = cartpole_nvc(params)
    pb = ctl.problem
    robot = pb.robot
    x0 = initial_state(robot, np.pi)
    res = simulate(ctl, x0, args.steps * params.ts)
    U = ctl.plan.copy()
    x = res.states[-1]
    disc = pb.discretization
    q, v, tau = x[: robot.nq].copy(), x[robot.nq :].copy(), np.zeros(robot.nv)
    model, data = robot.model, robot.model.createData()
    rows = [
        ("pin.aba, one call [us]", 1e3 * median_ms(lambda: pin.aba(model, data, q, v, tau), 20 * args.repeats)),
        ("pin.computeABADerivatives, one call [us]",
         1e3 * median_ms(lambda: pin.computeABADerivatives(model, data, q, v, tau), 20 * args.repeats)),
        ("rollout (aba only), N steps [ms]", median_ms(lambda: disc.rollout(x, U), args.repeats)),
        ("rollout + Jacobians, N steps [ms]", median_ms(lambda: disc.rollout_jacobians(x, U), args.repeats)),
        ("cost J(U) [ms]", median_ms(lambda: pb._cost(x, U), args.repeats)),
        ("adjoint: J and dJ/dU [ms]", median_ms(lambda: pb._adjoint(x, U), args.repeats)),
    ]
    c = res.compute_times * 1e3
    evals = None
    print(f"nvc_pin cart-pole benchmark, N = {pb.N}, dt = {pb.dt} s, {datetime.date.today()}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, pin {pin.__version__}")
    print(f"{'quantity':48s} {'median':>10s}")
    for name, val in rows:
        print(f"{name:48s} {val:10.3f}")
    print(f"{'NVC control update, closed loop [ms]':48s} {np.median(c):10.3f}")
    print(f"{'  p90 / max [ms]':48s} {np.percentile(c, 90):10.3f} / {c.max():.3f}")
    print(f"{'real-time factor (ts / median update)':48s} {params.ts * 1e3 / np.median(c):10.2f}")
    print(f"{'accepted updates':48s} {res.accepted.mean():10.2%}")
    return evals


if __name__ == "__main__":
    main()
