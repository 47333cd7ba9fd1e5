"""Milliseconds per control update of the legged trot, the Python discretization beside the compiled one.

For each backend of ``--backends`` (``python``: every loop in Python; ``auto``: the compiled modules,
``legged_steps`` among them), ``legged_setup(robot, "trot", plant)`` runs for ``--duration`` seconds
with ``run_legged``; its ``compute`` is the time of each whole controller call. The closed loop is
chaotic (rounding changes the trajectory after a few updates), so the two runs are compared by their
time per update and by whether the robot stays up, not by their trajectories. Prints one line per
backend (median and 90th percentile [ms], status, the load average before the run). Run from the
repository root: ``python benchmarks/bench_legged_trot.py [--robot go1] [--speed 0.3] [--duration 5]``.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from nvc_pin.experiments.legged.setup import legged_setup
from nvc_pin.systems.legged.run import run_legged


def measure(robot: str, backend: str, plant: str, speed: float, duration: float) -> dict:
    """One run's time per update [ms] (median, 90th percentile), status and fall time [s]."""
    s = legged_setup(robot, "trot", plant, speed=speed, backend=backend)
    run = run_legged(s.legged, s.controller, s.plant, duration)
    ms = 1e3 * np.asarray(run.compute)
    return {"backend": backend, "disc": type(s.controller.problem.discretization).__name__,
            "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "updates": int(ms.size),
            "status": run.status, "fell_at": run.fell_at}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="go1")
    ap.add_argument("--plant", default="mujoco")
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--backends", nargs="+", default=["python", "auto"])
    a = ap.parse_args()
    for backend in a.backends:
        load = os.getloadavg()[0]
        r = measure(a.robot, backend, a.plant, a.speed, a.duration)
        fell = "" if r["fell_at"] is None else f" at {r['fell_at']:.2f} s"
        print(f"{a.robot} trot {a.speed} m/s on {a.plant}, backend {backend} ({r['disc']}): median "
              f"{r['median_ms']:.1f} ms, p90 {r['p90_ms']:.1f} ms over {r['updates']} updates, {r['status']}{fell}, "
              f"load {load:.2f}", flush=True)


if __name__ == "__main__":
    main()
