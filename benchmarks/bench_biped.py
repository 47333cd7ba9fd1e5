"""Three-link biped closed loop (NVC, Table II: T = 1.0 s, ts = 0.01 s, N = 100): time per control step.

Walks from rest for ``--duration`` seconds with the compiled loops
(``nvc_pin/backends/native/hybrid_sweeps.cpp`` and the other native modules), once per number of
Algorithm I iterations per control step in ``--iterations``, and once with the pure-Python path (a
child process under ``NVC_PIN_NATIVE=0``, the default iterations), and prints medians per 10 ms
control step: the controller, the line search's cost evaluations (mean), the plant (RK4, 2
substeps), the whole period (controller + plant + bookkeeping), and the real-time factors of the
whole loop (simulated time / wall time, and / this process's CPU time). This machine is shared:
quote ratios from one run.

Run: ``python benchmarks/bench_biped.py [--duration 20] [--iterations 1,2,3] [--python-duration 10] [--json F]``.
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


def measure(duration: float, iterations: int) -> dict:
    """One walk from rest in this process; per-step medians [ms] and whole-loop real-time factors."""
    use_native = native.load("hybrid_sweeps") is not None
    loop = BipedLoop(BipedParams(backend="auto" if use_native else "python",
                                 nvc=NVCSettings.biped(iterations=iterations)))
    evaluations = []

    def count(i, t, x, u):
        evaluations.append(loop.controller.last_info.evaluations)

    run = loop.run(biped.standing_state(), duration, callback=count)
    run.plant = loop.plant_record()
    s = summarize(run, loop)
    return {
        "path": "compiled" if use_native else "python (NVC_PIN_NATIVE=0)",
        "iterations": iterations,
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


def iteration_counts(text: str) -> list[int]:
    """``"1,2,3"`` -> ``[1, 2, 3]``; each an integer >= 1."""
    try:
        counts = [int(t) for t in text.split(",")]
    except ValueError:
        raise SystemExit(f"--iterations: expected integers >= 1 separated by commas, got {text!r}") from None
    if not counts or min(counts) < 1:
        raise SystemExit(f"--iterations: expected integers >= 1 separated by commas, got {text!r}")
    return counts


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time of the compiled run [s]")
    ap.add_argument("--iterations", default="1,2,3", help="iterations per control step of the compiled rows")
    ap.add_argument("--python-duration", type=float, default=10.0, help="simulated time of the Python run [s]")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--child", type=float, default=None, help=argparse.SUPPRESS)  # one measurement, JSON out
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(measure(args.child, BipedParams().nvc.iterations)))
        return
    rows = []
    if native.load("hybrid_sweeps") is None:
        print(f"compiled hybrid sweeps unavailable: {native.status('hybrid_sweeps')['reason']}")
    else:
        rows += [measure(args.duration, n) for n in iteration_counts(args.iterations)]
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
    head = ("path", "iterations", "sim [s]", "steps", "ctrl ms", "evals/step", "plant ms", "total ms", "total p90", "RTF wall", "RTF cpu")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print(
            f"| {r['path']} | {r['iterations']} | {r['duration_s']:.0f} | {r['steps']} | {r['controller_ms']:.2f} | "
            f"{r['evaluations']:.1f} | {r['plant_ms']:.3f} | "
            f"{r['total_ms']:.2f} | {r['total_p90_ms']:.2f} | {r['rtf_wall']:.2f} | {r['rtf_cpu']:.2f} |"
        )
    python = rows[-1]
    same = [r for r in rows[:-1] if r["iterations"] == python["iterations"]]
    if same:
        print(f"compiled / python speed-up of the whole period (medians, {python['iterations']} iterations): "
              f"{python['total_ms'] / same[0]['total_ms']:.1f}x")
    for r in rows[1:-1]:
        print(f"{r['iterations']} / {rows[0]['iterations']} iterations, controller time (medians): "
              f"{r['controller_ms'] / rows[0]['controller_ms']:.2f}x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
