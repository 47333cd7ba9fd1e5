"""Three-link biped closed loop (NVC, Table II: T = 1.0 s, ts = 0.01 s, N = 100): time per control step.

Walks from rest for ``--duration`` seconds, once per row and plant (``--plants``: the hybrid model by
RK4 on 2 substeps, solving the contact; MuJoCo on the same URDF), and prints medians per 10 ms control
step: the controller, the line search's cost evaluations (mean), the plant, the whole period
(controller + plant + bookkeeping), and the real-time factors of the whole loop (simulated time /
wall time, and / this process's CPU time). The rows:

* ``default``: :class:`~nvc_pin.experiments.biped.params.BipedParams` as it is (three Algorithm I
  iterations per step, the stance on the pinned chain's generated code, the whole update in one
  compiled call);
* ``paper loop``: the same with one iteration;
* ``paper loop, earlier code``: one iteration on the code the compiled path ran before the pinned
  stance and the compiled update: the contact solve (``stance="contact"``) and Algorithm I in Python
  over the compiled sweeps (``nvc.backend="python"``);
* ``default, pure Python``: a child process under ``NVC_PIN_NATIVE=0`` (hybrid plant,
  ``--python-duration`` seconds).

This machine is shared: quote ratios from one run.

Run: ``python benchmarks/bench_biped.py [--duration 20] [--plants hybrid,mujoco] [--python-duration 10] [--json F]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

import numpy as np
import pinocchio as pin

from nvc_pin.backends import native
from nvc_pin.control import NVCSettings
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, summarize
from nvc_pin.systems.biped import model as biped

#: row name -> (changes to NVCSettings.biped(), changes to BipedParams)
ROWS = {
    "default": ({}, {}),
    "paper loop": ({"iterations": 1}, {}),
    "paper loop, earlier code": ({"iterations": 1, "backend": "python"}, {"stance": "contact"}),
}


def measure(name: str, plant: str, duration: float, nvc: dict, params: dict) -> dict:
    """One walk from rest in this process; per-step medians [ms] and whole-loop real-time factors."""
    loop = BipedLoop(BipedParams(plant=plant, nvc=NVCSettings.biped(**nvc), **params))
    evaluations = []

    def count(i, t, x, u):
        evaluations.append(loop.controller.last_info.evaluations)

    run = loop.run(biped.standing_state(), duration, callback=count)
    run.plant = loop.plant_record()
    s = summarize(run, loop)
    return {
        "row": name,
        "plant": plant,
        "iterations": loop.params.nvc.iterations,
        "stance": loop.stance,
        "compiled_update": bool(loop.controller.last_info.compiled),
        "native": native.load("hybrid_sweeps") is not None,
        "duration_s": s["duration"],
        "fell": s["fell"],
        "steps": s["steps"],
        "controller_ms": float(np.median(run.compute_times) * 1e3),
        "evaluations": float(np.mean(evaluations)),
        "plant_ms": float(np.median(run.plant_times) * 1e3),
        "total_ms": float(np.median(run.loop_times) * 1e3),
        "total_p90_ms": float(np.percentile(run.loop_times, 90) * 1e3),
        "rtf_wall": s["realtime_factor_with_plant"],
        "rtf_cpu": s["realtime_factor_cpu_with_plant"],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time per compiled row [s]")
    ap.add_argument("--plants", default="hybrid,mujoco", help="comma-separated: hybrid, mujoco")
    ap.add_argument("--python-duration", type=float, default=10.0, help="simulated time of the pure-Python row [s]")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--child", type=float, default=None, help=argparse.SUPPRESS)  # one measurement, JSON out
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(measure("default, pure Python", "hybrid", args.child, {}, {})))
        return 0
    plants = [p for p in args.plants.split(",") if p]
    if not plants or set(plants) - {"hybrid", "mujoco"}:
        print(f"--plants {args.plants!r}: expected hybrid and/or mujoco", file=sys.stderr)
        return 2
    rows = []
    if native.load("hybrid_sweeps") is None:
        print(f"compiled hybrid sweeps unavailable: {native.status('hybrid_sweeps')['reason']}")
    else:
        rows += [measure(name, plant, args.duration, *ROWS[name]) for plant in plants for name in ROWS]
    env = dict(os.environ, NVC_PIN_NATIVE="0")
    out = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--child", str(args.python_duration)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(
        f"nvc_pin biped benchmark (T = {BipedParams().horizon} s, ts = 0.01 s, N = {round(BipedParams().horizon / 0.01)}; "
        f"walk from rest), {datetime.date.today()}, "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, pin {pin.__version__}"
    )
    head = ("row", "plant", "iterations", "sim [s]", "steps", "ctrl ms", "evals/step", "plant ms", "total ms",
            "total p90", "RTF wall", "RTF cpu")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print(
            f"| {r['row']} | {r['plant']} | {r['iterations']} | {r['duration_s']:.0f} | {r['steps']} | "
            f"{r['controller_ms']:.2f} | {r['evaluations']:.1f} | {r['plant_ms']:.3f} | "
            f"{r['total_ms']:.2f} | {r['total_p90_ms']:.2f} | {r['rtf_wall']:.2f} | {r['rtf_cpu']:.2f} |"
        )
    by = {(r["row"], r["plant"]): r for r in rows}
    for plant in plants:
        new, old = by.get(("paper loop", plant)), by.get(("paper loop, earlier code", plant))
        if new and old:
            print(f"{plant}: one iteration, earlier code / now, controller time (medians): "
                  f"{old['controller_ms'] / new['controller_ms']:.2f}x")
    default, python = by.get(("default", "hybrid")), by.get(("default, pure Python", "hybrid"))
    if default and python:
        print(f"hybrid: pure Python / compiled, whole period of the default (medians): "
              f"{python['total_ms'] / default['total_ms']:.1f}x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
