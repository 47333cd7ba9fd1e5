"""Cart-pole, the robust NVC (``CartPoleParams()``, N = 200): compute time per control update and its parts.

Prints tables of values measured in one run (this machine is noisy: quote ratios from one run).
Run: ``python benchmarks/bench_cartpole.py [--steps 1200] [--repeats 200]``.
``nvc-pin bench cartpole`` compares the whole update with iLQR and Crocoddyl.

The closed loop runs from theta0 = pi on ``PlantSpec()`` (RK4, 5 substeps per period: not the
controller's model). Each update is split by timing the calls it makes, each part exclusive of
the parts it calls: the closed-loop rollouts of the pre-stabilised rollout (candidates and the
first rollout of an update), the cost ``J`` of each rollout, the cost with its gradient, the
costates (vector-Jacobian products on the generated step, else the step Jacobians), the feedback
gains (a derivative sweep and a Riccati pass, every ``gain_every`` updates), eq. (8), the shift of
plan, nominal and gains, and the rest (Python around them). The parts are means over all updates,
so they add up to the mean update; the wrappers add ~1 us per call, so the split's total is a little
above the unwrapped closed loop's, which is printed beside it.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from collections import defaultdict

import numpy as np
import pinocchio as pin

from nvc_pin.experiments.bench.timing import median_ms
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import PlantSpec
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state


class PhaseTimer:
    """Wraps methods of objects with timers; each label gets its calls' time minus that of the
    wrapped calls they make (exclusive time) [s], accumulated until :meth:`take`."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._children: list[float] = []

    def wrap(self, obj, attr: str, label: str) -> bool:
        """Time ``obj.attr`` as ``label`` (an instance attribute shadows the method); ``False``
        when ``obj`` has no such attribute."""
        f = getattr(obj, attr, None)
        if f is None:
            return False

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            self._children.append(0.0)
            try:
                return f(*args, **kwargs)
            finally:
                inner = self._children.pop()
                dt = time.perf_counter() - t0
                self.seconds[label] += dt - inner
                self.calls[label] += 1
                if self._children:
                    self._children[-1] += dt

        setattr(obj, attr, timed)
        return True

    def take(self) -> tuple[dict, dict]:
        """The times and call counts since the last call, then reset."""
        out = dict(self.seconds), dict(self.calls)
        self.seconds.clear()
        self.calls.clear()
        return out


#: the parts of an update, in the order of the table
PARTS = ("closed-loop rollouts", "cost J", "cost + gradient", "costates", "gains (sweep + Riccati)", "eq. (8)",
         "shift")


def update_split(steps: int, generated) -> dict:
    """Closed loop of ``steps`` control steps from theta0 = pi on the RK4 x 5 plant with every part
    of the update timed (see the module's notes): mean time per update of each part [ms], calls per
    update, and the median / mean update of the same run [ms]."""
    ctl = cartpole_nvc(CartPoleParams(generated=generated))
    pb, fb = ctl.problem, ctl.feedback
    timer = PhaseTimer()
    timer.wrap(fb, "rollout", "closed-loop rollouts")
    timer.wrap(pb.cost_model, "total", "cost J")
    timer.wrap(pb.cost_model, "total_and_gradients", "cost + gradient")
    if getattr(pb.discretization, "uses_generated", False):  # by vector-Jacobian products
        timer.wrap(pb.discretization, "feedback_costates", "costates")
    else:  # the discretization declines (returns None) and the step Jacobians are used
        timer.wrap(fb, "_costates_by_jacobians", "costates")
    timer.wrap(fb, "_gains", "gains (sweep + Riccati)")
    timer.wrap(ctl, "_direction_and_decrease", "eq. (8)")
    timer.wrap(ctl, "shift", "shift")
    logs = []
    robot = pb.robot
    spec = PlantSpec()
    evaluations = []

    def after_step(*_):
        logs.append(timer.take())
        evaluations.append(ctl.last_info.evaluations)

    res = simulate(ctl, initial_state(robot, np.pi), steps * ctl.dt, plant=spec.build(robot, ctl.dt),
                   callback=after_step)
    total = res.compute_times
    parts = {k: np.array([lg[0].get(k, 0.0) for lg in logs]) for k in PARTS}
    calls = {k: float(np.mean([lg[1].get(k, 0) for lg in logs])) for k in PARTS}
    out = {"median": 1e3 * float(np.median(total)), "mean": 1e3 * float(np.mean(total)),
           "generated": bool(getattr(pb.discretization, "uses_generated", False)),
           "parts": {k: 1e3 * float(v.mean()) for k, v in parts.items()}, "calls": calls,
           "accepted": float(res.accepted.mean()), "evaluations": float(np.mean(evaluations)),
           "evaluations_median": float(np.median(evaluations))}
    out["rest"] = out["mean"] - sum(out["parts"].values())
    return out


def rollout_rows(x: np.ndarray, U: np.ndarray, repeats: int) -> list[tuple[str, float]]:
    """Median times [ms] of the horizon's rollouts and sweeps from ``x`` under ``U``, on the generated
    step (when it can be made) and on Pinocchio's algorithms."""
    rows = []
    for gen in (True, False):
        tag = "generated step" if gen else "Pinocchio"
        c = cartpole_nvc(CartPoleParams(generated="auto" if gen else False))
        disc, fb = c.problem.discretization, c.feedback
        if gen and not disc.uses_generated:
            continue
        fb.update(disc.rollout(x, U).copy(), U)  # a nominal and gains, so the rollout is closed loop
        rows += [
            (f"open-loop rollout, N steps, {tag} [ms]", median_ms(lambda disc=disc: disc.rollout(x, U), repeats)),
            # forget(): time the sweep itself, not the memo's reuse of the previous call
            (f"rollout + Jacobians, N steps, {tag} [ms]",
             median_ms(lambda disc=disc: (disc.forget(), disc.rollout_jacobians(x, U)), repeats)),
            (f"closed-loop rollout + J, N steps, {tag} [ms]", median_ms(lambda fb=fb: fb.cost(x, U), repeats)),
            (f"closed-loop J + costates + gradient, {tag} [ms]",
             median_ms(lambda fb=fb: fb.adjoint(x, U), repeats)),
        ]
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1200, help="closed-loop control steps timed (from theta0 = pi)")
    ap.add_argument("--repeats", type=int, default=200, help="repeats of each primitive")
    args = ap.parse_args()
    params = CartPoleParams()
    ctl = cartpole_nvc(params)
    pb = ctl.problem
    robot = pb.robot
    spec = PlantSpec()
    x0 = initial_state(robot, np.pi)
    res = simulate(ctl, x0, args.steps * params.ts, plant=spec.build(robot, params.ts))
    U = ctl.plan.copy()
    x = res.states[-1]
    q, v, tau = x[: robot.nq].copy(), x[robot.nq :].copy(), np.zeros(robot.nv)
    model, data = robot.model, robot.model.createData()
    rows = [
        ("pin.aba, one call [us]", 1e3 * median_ms(lambda: pin.aba(model, data, q, v, tau), 20 * args.repeats)),
        ("pin.computeABADerivatives, one call [us]",
         1e3 * median_ms(lambda: pin.computeABADerivatives(model, data, q, v, tau), 20 * args.repeats)),
    ]
    rows += rollout_rows(x, U, args.repeats)
    rows.append(("cost J(X, U) alone [ms]", median_ms(lambda: pb.cost_model.total(res.states[-pb.N - 1:], U, pb.dt),
                                                      args.repeats)))
    splits = [update_split(args.steps, g) for g in ("auto", False)]
    c = res.compute_times * 1e3
    print(f"nvc_pin cart-pole benchmark, robust NVC (CartPoleParams()), N = {pb.N}, dt = {pb.dt} s, plant RK4 x 5, "
          f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load average {', '.join(f'{a:.2f}' for a in os.getloadavg())}, pin {pin.__version__}")
    print(f"{'quantity':56s} {'median':>10s}")
    for name, val in rows:
        print(f"{name:56s} {val:10.3f}")
    print(f"{'NVC control update, closed loop [ms]':56s} {np.median(c):10.3f}")
    print(f"{'  p90 / max [ms]':56s} {np.percentile(c, 90):10.3f} / {c.max():.3f}")
    print(f"{'real-time factor (ts / median update)':56s} {params.ts * 1e3 / np.median(c):10.2f}")
    print(f"{'accepted updates':56s} {res.accepted.mean():10.2%}")
    print(f"closed-loop update split, {args.steps} steps from theta0 = pi (mean per update [ms], calls per update):")
    print(f"{'':28s} {'generated step':>22s} {'Pinocchio':>22s}")
    for k in PARTS:
        cells = " ".join(f"{sp['parts'][k]:12.3f} ({sp['calls'][k]:5.1f}x)" for sp in splits)
        print(f"{k:28s} {cells}")
    print(f"{'rest (Python around them)':28s} " + " ".join(f"{sp['rest']:12.3f} {'':8s}" for sp in splits))
    print(f"{'mean update (split run)':28s} " + " ".join(f"{sp['mean']:12.3f} {'':8s}" for sp in splits))
    print(f"{'median update (split run)':28s} " + " ".join(f"{sp['median']:12.3f} {'':8s}" for sp in splits))
    print(f"{'line-search candidates per update':28s} "
          + " ".join(f"{sp['evaluations']:12.1f} (median {sp['evaluations_median']:.0f})" for sp in splits))
    print(f"(unwrapped closed loop above: median {np.median(c):.3f} ms, mean {np.mean(c):.3f} ms, generated step)")


if __name__ == "__main__":
    main()
