"""What the biped's line search spends, and what cheaper searches keep: one change at a time.

Each row is the biped's default controller (:meth:`nvc_pin.control.NVCSettings.biped`: Table II,
three Algorithm I iterations per 10 ms control step, every line search from the full step) with one
change, walking from rest on a plant that is not the controller's model (``--plants``: the hybrid
model by RK4, 2 substeps; MuJoCo on the same URDF). Per row and plant: whether it fell, the
touchdowns, the mean cost evaluations (line-search candidates) per control step, the median
controller time per step and the real-time factor of the whole loop (simulated / wall time).

The rows:

* ``default``: three iterations, ``beta = 0, 1, ...`` in every search;
* ``1 iteration``: the paper's loop;
* ``step memory``: each search starts at the last accepted ``beta`` (one longer when that step
  achieved ``grow_ratio`` of its first-order predicted decrease), within the control step and
  across control steps (``step_memory=True``; Algorithm I's acceptance test);
* ``step memory, grow 0``: the same, always trying one step longer first (``grow_ratio=0``);
* ``feedback rollout`` (one or three iterations): the pre-stabilised rollout of
  :mod:`nvc_pin.control.feedback_rollout` on the hybrid model (its Python twin: the hybrid
  discretization has no compiled closed loop), gains from the Riccati pass along the step
  Jacobians, impacts included.

It also prints, for the default (a separate, untimed walk of at most 10 s), how much of a rejected
candidate's rollout an exact early rejection would skip (every candidate after a search's first,
which is evaluated by a derivative sweep for the next step's reuse): a candidate fails Algorithm I's test once its running cost so far passes
``J(v) - dJ_min`` (the running cost is non-negative), and the table gives where along the horizon
that happens (the fraction of the horizon rolled out before the bound is passed).

Run: ``python benchmarks/ablation_biped.py [--duration 30] [--plants hybrid,mujoco] [--json F]``.
One process, one walk at a time; quote ratios from one run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys

import numpy as np

from nvc_pin.control import NVCSettings
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, summarize
from nvc_pin.systems.biped import model as biped

#: row name -> the change to NVCSettings.biped()
ROWS = {
    "default": {},
    "1 iteration": {"iterations": 1},
    "step memory": {"step_memory": True},
    "step memory, grow 0": {"step_memory": True, "grow_ratio": 0.0},
    "feedback rollout, 1 iteration": {"rollout": "feedback", "iterations": 1},
    "feedback rollout": {"rollout": "feedback"},
}


class PartialCosts:
    """Wraps the controller's problem so that every line-search candidate's rollout is also scored
    by where its running cost passes the search's bound ``J(v) - dJ_min`` (the fraction of the
    horizon before it; 1 when only the terminal cost or nothing passes it)."""

    def __init__(self, controller):
        self.problem = controller.problem
        self.dJ_min = controller.settings.dJ_min
        self.fractions: list[float] = []
        self.J = None
        problem = self.problem
        evaluate_cost, evaluate_adjoint = problem.evaluate_cost, problem.evaluate_adjoint
        evaluate_nvc_update = problem.evaluate_nvc_update

        def adjoint(x0, U):
            sol = evaluate_adjoint(x0, U)
            self.J = sol.J
            return sol

        def nvc_update(*args):
            out = evaluate_nvc_update(*args)
            self.J = None if out is None else out[0]
            return out

        def cost(x0, U):
            J = evaluate_cost(x0, U)
            if self.J is not None and J >= self.J - self.dJ_min:
                self.fractions.append(self._passed(x0, U))
            return J

        problem.evaluate_adjoint, problem.evaluate_cost, problem.evaluate_nvc_update = adjoint, cost, nvc_update

    def _passed(self, x0: np.ndarray, U: np.ndarray) -> float:
        p, c = self.problem, self.problem.cost_model
        X = p.discretization.rollout(x0, U)
        E = c.errors(X[:-1])
        running = np.cumsum(0.5 * p.dt * np.einsum("ki,ki->k", E, E @ c.Q))
        bound = self.J - self.dJ_min
        return float(np.argmax(running >= bound)) / len(running) if running[-1] >= bound else 1.0


def walk(plant: str, changes: dict, duration: float, partial: bool) -> dict:
    """One walk from rest; its outcome, evaluations, controller time and real-time factor."""
    loop = BipedLoop(BipedParams(plant=plant, nvc=NVCSettings.biped(**changes)))
    scorer = PartialCosts(loop.controller) if partial else None
    evaluations: list[int] = []

    def count(i, t, x, u):
        evaluations.append(loop.controller.last_info.evaluations)

    run = loop.run(biped.standing_state(), duration, callback=count)
    run.plant = loop.plant_record()
    s = summarize(run, loop)
    out = {"fell": bool(s["fell"]), "steps": int(s["steps"]), "evaluations": float(np.mean(evaluations)),
           "controller_ms": float(np.median(run.compute_times) * 1e3), "rtf": float(s["realtime_factor_with_plant"])}
    if scorer is not None and scorer.fractions:
        f = np.asarray(scorer.fractions)
        out["early_rejection"] = {"rejected": int(f.size), "median_fraction": float(np.median(f)),
                                  "mean_fraction": float(f.mean()),
                                  "deciles": np.percentile(f, [10, 25, 50, 75, 90]).round(3).tolist()}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time per walk [s]")
    ap.add_argument("--plants", default="hybrid,mujoco", help="comma-separated: hybrid, mujoco")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args()
    plants = [p for p in args.plants.split(",") if p]
    if not plants or set(plants) - {"hybrid", "mujoco"}:
        print(f"--plants {args.plants!r}: expected hybrid and/or mujoco", file=sys.stderr)
        return 2
    print(f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.machine()}, {os.cpu_count()} cores, "
          f"{args.duration:g} s per walk")
    rows = []
    for plant in plants:
        print(f"\nplant: {plant}")
        print("| setting | fell | touchdowns | evaluations per step | controller ms per step | real-time factor |")
        print("|---|---|---|---|---|---|")
        for name, changes in ROWS.items():
            r = {"plant": plant, "setting": name, "changes": changes,
                 **walk(plant, changes, args.duration, partial=False)}
            rows.append(r)
            print(f"| {name} | {'yes' if r['fell'] else 'no'} | {r['steps']} | {r['evaluations']:.1f} | "
                  f"{r['controller_ms']:.2f} | {r['rtf']:.2f} |", flush=True)
        scored = walk(plant, {}, min(args.duration, 10.0), partial=True)  # not timed: it rolls each one out again
        er = scored.get("early_rejection")
        if er:
            rows.append({"plant": plant, "setting": "default, candidates scored", **scored})
            print(f"default, first {min(args.duration, 10.0):g} s: {er['rejected']} rejected candidates (after each "
                  "search's first); an exact early rejection would roll out "
                  f"{er['mean_fraction']:.2f} of the horizon on average (median {er['median_fraction']:.2f}, "
                  f"deciles {er['deciles']}), saving {1 - er['mean_fraction']:.0%} of their rollouts")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": platform.node(),
                       "duration": args.duration, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
