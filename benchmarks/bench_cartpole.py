"""Cart-pole at Table II (N = 440): compute time per NVC control update and its parts.

Prints a table of medians measured in one run (this machine is noisy: quote ratios from
one run). Run: ``python benchmarks/bench_cartpole.py [--steps 600] [--repeats 200]``.
``nvc-pin bench cartpole`` compares the whole update with iLQR and Crocoddyl.

The closed-loop rows split each update into the compiled calls (derivative sweeps of the whole
horizon, everything else compiled) and the Python around them, and count the updates that
needed a single full sweep (the speculative first candidate accepted, the previous plan's
sweep found shifted in the memo); the others pay a second sweep.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import numpy as np
import pinocchio as pin

from nvc_pin.bench import median_ms
from nvc_pin.cartpole import CartPoleParams, cartpole_nvc, initial_state
from nvc_pin.simulate import simulate


class _Timed:
    """A compiled module whose calls are timed: ``seconds[name]`` and full sweeps (``start == 0``)."""

    def __init__(self, module, log: dict):
        self._module, self._log = module, log

    def __getattr__(self, name):
        f = getattr(self._module, name)

        def timed(*args):
            t0 = time.perf_counter()
            out = f(*args)
            key = "full sweep" if name == "sweep" and args[5] == 0 else "other compiled"
            self._log[key] = self._log.get(key, 0.0) + time.perf_counter() - t0
            self._log[key + " calls"] = self._log.get(key + " calls", 0) + 1
            return out

        return timed


def update_breakdown(duration: float) -> dict:
    """Closed loop from theta0 = pi with every compiled call timed: the share of one-sweep updates
    and the median split of those updates [ms]."""
    ctl = cartpole_nvc(CartPoleParams())
    pb = ctl.problem
    log: dict = {}
    pb.discretization._native = _Timed(pb.discretization._native, log)
    pb.cost_model._native = _Timed(pb.cost_model._native, log)
    pb._costates.native = _Timed(pb._costates.native, log)
    steps = []
    improve = ctl.improve

    def timed_improve(x0, V):
        log.clear()
        t0 = time.perf_counter()
        out = improve(x0, V)
        steps.append((time.perf_counter() - t0, dict(log)))
        return out

    ctl.improve = timed_improve
    simulate(ctl, initial_state(pb.robot, np.pi), duration, progress=False)
    one = [(t, lg) for t, lg in steps if lg.get("full sweep calls", 0) == 1]
    sweep = np.array([lg["full sweep"] for _, lg in one])
    other = np.array([lg.get("other compiled", 0.0) for _, lg in one])
    total = np.array([t for t, _ in one])
    return {"share": len(one) / len(steps), "total": 1e3 * np.median(total), "sweep": 1e3 * np.median(sweep),
            "other": 1e3 * np.median(other), "python": 1e3 * np.median(total - sweep - other)}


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
        # forget(): time the sweep itself, not the memo's reuse of the previous call
        ("rollout + Jacobians, N steps [ms]",
         median_ms(lambda: (disc.forget(), disc.rollout_jacobians(x, U)), args.repeats)),
        ("cost J(U) [ms]", median_ms(lambda: pb._cost(x, U), args.repeats)),
        ("adjoint: J and dJ/dU [ms]", median_ms(lambda: (disc.forget(), pb._adjoint(x, U)), args.repeats)),
    ]
    split = update_breakdown(args.steps * params.ts)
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
    print(f"{'updates with one full sweep (the others: two)':48s} {split['share']:10.2%}")
    print(f"{'  one-sweep update, median [ms]':48s} {split['total']:10.3f}")
    print(f"{'    of which the compiled sweep [ms]':48s} {split['sweep']:10.3f}")
    print(f"{'    other compiled work [ms]':48s} {split['other']:10.3f}")
    print(f"{'    Python [ms]':48s} {split['python']:10.3f}")
    return evals


if __name__ == "__main__":
    main()
