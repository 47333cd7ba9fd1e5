"""What makes the biped's controller fast, and what cheaper line searches keep: one change at a time.

Each row is the biped's default controller (:class:`~nvc_pin.experiments.biped.params.BipedParams`
with :meth:`NVCSettings.biped() <nvc_pin.control.NVCSettings.biped>`: Table II, three Algorithm I
iterations per 10 ms control step, every line search from the full step; the stance on the chain
pinned at the stance toe; the whole update in one compiled call, candidates rejected exactly once
their running cost reaches ``J(v) - dJ_min``) with one change, walking from rest on a plant that is not
the controller's model (``--plants``: the hybrid model by RK4, 2 substeps, solving the contact; MuJoCo
on the same URDF). Per row and plant: whether it fell, the touchdowns, the mean cost evaluations
(line-search candidates) per control step, the median controller time per step and the real-time
factor of the whole loop (simulated / wall time).

The rows:

* ``default``;
* ``no early rejection``: every candidate rolled out to the end (the same decisions, bit for bit);
* ``contact stance``: the controller's model solves the contact (``pin.constraintDynamics`` in the
  compiled loops) instead of the pinned chain's generated code (the same model to rounding);
* ``Python loop``: Algorithm I in Python over the compiled sweeps (``nvc.backend="python"``: the
  same decisions), the pinned stance;
* ``Python loop and contact stance``: both, the code the default ran on before the compiled update;
* ``1 iteration``: the paper's loop;
* ``step memory``: each search starts at the last accepted ``beta`` (one longer when that step
  achieved ``grow_ratio = 0.6`` of its first-order predicted decrease), within the control step
  and across control steps (``step_memory=True``); ``step memory from one longer``: always one longer
  first (``grow_ratio = 0``);
* ``feedback rollout with 1 iteration``: the pre-stabilised rollout of
  :mod:`nvc_pin.control.feedback_rollout` on the hybrid model (its Python twin: the hybrid
  discretization has no compiled closed loop), gains from the Riccati pass along the step
  Jacobians, impacts included.

Run: ``python benchmarks/ablation_biped.py [--duration 30] [--plants hybrid,mujoco] [--rows NAME,...] [--json F]``.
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

#: row name -> (changes to NVCSettings.biped(), changes to BipedParams, early rejection)
ROWS = {
    "default": ({}, {}, True),
    "no early rejection": ({}, {}, False),
    "contact stance": ({}, {"stance": "contact"}, True),
    "Python loop": ({"backend": "python"}, {}, True),
    "Python loop and contact stance": ({"backend": "python"}, {"stance": "contact"}, True),
    "1 iteration": ({"iterations": 1}, {}, True),
    "step memory": ({"step_memory": True, "grow_ratio": 0.6}, {}, True),
    "step memory from one longer": ({"step_memory": True, "grow_ratio": 0.0}, {}, True),
    "feedback rollout with 1 iteration": ({"rollout": "feedback", "iterations": 1}, {}, True),
}


def walk(plant: str, row: tuple[dict, dict, bool], duration: float) -> dict:
    """One walk from rest; its outcome, evaluations, controller time and real-time factor."""
    nvc, params, early = row
    loop = BipedLoop(BipedParams(plant=plant, nvc=NVCSettings.biped(**nvc), **params))
    compiled = loop.controller.compiled_update
    if hasattr(compiled, "early_rejection"):
        compiled.early_rejection = early
    evaluations: list[int] = []

    def count(i, t, x, u):
        evaluations.append(loop.controller.last_info.evaluations)

    run = loop.run(biped.standing_state(), duration, callback=count)
    run.plant = loop.plant_record()
    s = summarize(run, loop)
    return {"fell": bool(s["fell"]), "steps": int(s["steps"]), "evaluations": float(np.mean(evaluations)),
            "controller_ms": float(np.median(run.compute_times) * 1e3), "rtf": float(s["realtime_factor_with_plant"]),
            "compiled_update": bool(loop.controller.last_info.compiled)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time per walk [s]")
    ap.add_argument("--plants", default="hybrid,mujoco", help="comma-separated: hybrid, mujoco")
    ap.add_argument("--rows", default=",".join(ROWS), help="comma-separated row names (default: all)")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args()
    plants = [p for p in args.plants.split(",") if p]
    if not plants or set(plants) - {"hybrid", "mujoco"}:
        print(f"--plants {args.plants!r}: expected hybrid and/or mujoco", file=sys.stderr)
        return 2
    names = [n.strip() for n in args.rows.split(",") if n.strip()]
    unknown = [n for n in names if n not in ROWS]
    if unknown or not names:
        print(f"--rows {args.rows!r}: unknown {unknown}; expected some of {list(ROWS)}", file=sys.stderr)
        return 2
    print(f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.machine()}, {os.cpu_count()} cores, "
          f"{args.duration:g} s per walk")
    rows = []
    for plant in plants:
        print(f"\nplant: {plant}")
        print("| setting | fell | touchdowns | evaluations per step | controller ms per step | real-time factor |")
        print("|---|---|---|---|---|---|")
        for name in names:
            r = {"plant": plant, "setting": name, "changes": ROWS[name], **walk(plant, ROWS[name], args.duration)}
            rows.append(r)
            print(f"| {name} | {'yes' if r['fell'] else 'no'} | {r['steps']} | {r['evaluations']:.1f} | "
                  f"{r['controller_ms']:.2f} | {r['rtf']:.2f} |", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": platform.node(),
                       "duration": args.duration, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
