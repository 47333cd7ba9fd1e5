"""Our iLQR per control step: the compiled passes against the pure-Python passes.

Table II cart-pole in closed loop from theta0 = pi, one controller with ``backend="compiled"``
(``nvc_pin/backends/native/ilqr_passes.cpp``) and one with ``backend="python"`` (Python backward and
forward passes; both use the same compiled derivative sweep). At every step both start from
the compiled one's default plan and regularisation and the same state, one right after the
other, so they see the same load. Prints the medians and their ratio.
Run: ``python benchmarks/bench_ilqr.py [--steps 400] [--mode limited|unlimited]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nvc_pin.control.baselines.ilqr import ILQR
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=400, help="control steps timed (swing-up from theta0 = pi)")
    ap.add_argument("--mode", choices=("limited", "unlimited"), default="limited")
    args = ap.parse_args()
    p = CartPoleParams()
    problem = cartpole_problem(p)
    fast = ILQR(problem, mode=args.mode, u_min=-p.u_max, u_max=p.u_max, backend="compiled")
    slow = ILQR(cartpole_problem(p), mode=args.mode, u_min=-p.u_max, u_max=p.u_max, backend="python")
    x = initial_state(problem.robot, np.pi)
    t_fast, t_slow = np.empty(args.steps), np.empty(args.steps)
    for i in range(args.steps):
        slow.plan[:], slow.mu, slow._started = fast.plan, fast.mu, fast._started
        t0 = time.perf_counter()
        u = fast(i * p.ts, x)
        t1 = time.perf_counter()
        slow(i * p.ts, x)
        t2 = time.perf_counter()
        t_fast[i], t_slow[i] = t1 - t0, t2 - t1
        x = problem.discretization.step(x, u)
    f, s = 1e3 * np.median(t_fast), 1e3 * np.median(t_slow)
    print(f"iLQR {args.mode}, {args.steps} steps from theta0 = pi (median per control step):")
    print(f"  compiled passes {f:8.2f} ms   Python passes {s:8.2f} ms   ratio {s / f:5.1f}x")


if __name__ == "__main__":
    main()
