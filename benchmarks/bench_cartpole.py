"""Cart-pole at Table II (N = 440): compute time per NVC control update and its parts.

Prints a table of medians measured in one run (this machine is noisy: quote ratios from
one run). Run: ``python benchmarks/bench_cartpole.py [--steps 600] [--repeats 200]``.
``nvc-pin bench cartpole`` compares the whole update with iLQR and Crocoddyl.

The closed-loop rows split each update into the compiled calls (full derivative sweeps of the
horizon, NVC's compiled update, rollouts, other compiled work) and the Python around them, on the
generated step (the cart-pole default: costates by vector-Jacobian products, no sweep) and on
Pinocchio's algorithms (a derivative sweep, remembered across steps by the shift memo).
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

#: what each compiled call counts as in the closed-loop split
_KIND = {"sweep": "full sweep", "sweep_generated": "full sweep", "rollout": "rollouts",
         "rollout_generated": "rollouts", "adjoint_update": "adjoint", "adjoint_update_vjp": "adjoint"}


class _Timed:
    """A compiled module whose calls are timed: ``seconds[kind]`` (see ``_KIND``; a sweep that
    reuses the memo, ``start > 0``, counts as other compiled work)."""

    def __init__(self, module, log: dict):
        self._module, self._log = module, log

    def __getattr__(self, name):
        f = getattr(self._module, name)

        def timed(*args):
            t0 = time.perf_counter()
            out = f(*args)
            key = _KIND.get(name, "other compiled")
            if key == "full sweep" and args[5] != 0:
                key = "other compiled"
            self._log[key] = self._log.get(key, 0.0) + time.perf_counter() - t0
            self._log[key + " calls"] = self._log.get(key + " calls", 0) + 1
            return out

        return timed


KINDS = ("full sweep", "adjoint", "rollouts", "other compiled")


def update_breakdown(duration: float, generated) -> dict:
    """Closed loop from theta0 = pi with every compiled call timed: the median update and the
    medians of its parts [ms], and the share of updates that ran a full derivative sweep."""
    ctl = cartpole_nvc(CartPoleParams(generated=generated))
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
    total = np.array([t for t, _ in steps])
    parts = {k: np.array([lg.get(k, 0.0) for _, lg in steps]) for k in KINDS}
    python = total - sum(parts.values())
    out = {"total": 1e3 * np.median(total), "python": 1e3 * np.median(python),
           "sweep share": float(np.mean([lg.get("full sweep calls", 0) > 0 for _, lg in steps])),
           "generated": pb.discretization.uses_generated}
    out.update({k: 1e3 * np.median(v) for k, v in parts.items()})
    return out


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
    q, v, tau = x[: robot.nq].copy(), x[robot.nq :].copy(), np.zeros(robot.nv)
    model, data = robot.model, robot.model.createData()
    rows = [
        ("pin.aba, one call [us]", 1e3 * median_ms(lambda: pin.aba(model, data, q, v, tau), 20 * args.repeats)),
        ("pin.computeABADerivatives, one call [us]",
         1e3 * median_ms(lambda: pin.computeABADerivatives(model, data, q, v, tau), 20 * args.repeats)),
    ]
    for gen in (True, False):
        tag = "generated step" if gen else "Pinocchio"
        prob = cartpole_nvc(CartPoleParams(generated="auto" if gen else False)).problem
        disc = prob.discretization
        if gen and not disc.uses_generated:
            continue
        rows += [
            (f"rollout, N steps, {tag} [ms]", median_ms(lambda disc=disc: disc.rollout(x, U), args.repeats)),
            # forget(): time the sweep itself, not the memo's reuse of the previous call
            (f"rollout + Jacobians, N steps, {tag} [ms]",
             median_ms(lambda disc=disc: (disc.forget(), disc.rollout_jacobians(x, U)), args.repeats)),
            (f"NVC's compiled update, {tag} [ms]",
             median_ms(lambda prob=prob, disc=disc: (disc.forget(), prob._adjoint_update(
                 x, U, np.eye(1) / params.R, params.gamma, robot.u_min, robot.u_max)), args.repeats)),
        ]
    rows.append(("cost J(U) [ms]", median_ms(lambda: pb._cost(x, U), args.repeats)))
    splits = [update_breakdown(args.steps * params.ts, g) for g in ("auto", False)]
    c = res.compute_times * 1e3
    print(f"nvc_pin cart-pole benchmark, N = {pb.N}, dt = {pb.dt} s, {datetime.date.today()}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, pin {pin.__version__}")
    print(f"{'quantity':56s} {'median':>10s}")
    for name, val in rows:
        print(f"{name:56s} {val:10.3f}")
    print(f"{'NVC control update, closed loop [ms]':56s} {np.median(c):10.3f}")
    print(f"{'  p90 / max [ms]':56s} {np.percentile(c, 90):10.3f} / {c.max():.3f}")
    print(f"{'real-time factor (ts / median update)':56s} {params.ts * 1e3 / np.median(c):10.2f}")
    print(f"{'accepted updates':56s} {res.accepted.mean():10.2%}")
    print("closed-loop update split (medians of each part over all updates) [ms]:")
    print(f"{'':24s} {'update':>8s} " + " ".join(f"{k:>14s}" for k in KINDS) + f" {'Python':>8s} {'sweeps':>7s}")
    for sp in splits:
        label = "generated step" if sp["generated"] else "Pinocchio"
        print(f"{label:24s} {sp['total']:8.3f} " + " ".join(f"{sp[k]:14.3f}" for k in KINDS)
              + f" {sp['python']:8.3f} {sp['sweep share']:7.0%}")
    print("(sweeps: share of updates with a full derivative sweep; with the generated step NVC needs none)")


if __name__ == "__main__":
    main()
