"""Milliseconds per control update of the legged trot, the Python discretization beside the compiled one.

For each backend of ``--backends`` (``python``: every loop in Python; ``auto``: the compiled modules,
``legged_steps`` among them), ``legged_setup(robot, "trot", plant)`` runs for ``--duration`` seconds
with ``run_legged``; its ``compute`` is the time of each whole controller call. The closed loop is
chaotic (rounding changes the trajectory after a few updates), so the two runs are compared by their
time per update and by whether the robot stays up, not by their trajectories. Prints one line per
backend (median and 90th percentile [ms], status, the load average before the run).

On a shared machine the wall time of two runs made one after the other varies with the load, and the
closed loops differ; ``--replay`` instead records the states of one run of the defaults and feeds
them to fresh controllers in turn (:func:`variants`: the defaults, the Jacobian sweep on one thread,
no step memory in the line search, a 0.5 s horizon, the Python discretization), timing each call by its wall clock
and by the process's CPU time (``time.process_time``, both threads), alternately, so all see the
same load and the same states; it prints a table, with a baseline row (:func:`machine_loop_ms`) for
the machine's speed. Run from the repository root:
``python benchmarks/bench_legged_trot.py [--robot go1] [--speed 0.3] [--duration 5] [--replay]``.
"""

from __future__ import annotations

import argparse
import os
import time
from unittest import mock

import numpy as np

from nvc_pin.experiments.legged.setup import legged_setup, task_settings
from nvc_pin.systems.legged.robots import load_legged
from nvc_pin.systems.legged.discretization import ScheduledContactEuler
from nvc_pin.systems.legged.run import run_legged


def measure(robot: str, backend: str, plant: str, speed: float, duration: float) -> dict:
    """One run's time per update [ms] (median, 90th percentile), status and fall time [s]."""
    s = legged_setup(robot, "trot", plant, speed=speed, backend=backend)
    run = run_legged(s.legged, s.controller, s.plant, duration)
    ms = 1e3 * np.asarray(run.compute)
    return {"backend": backend, "disc": type(s.controller.problem.discretization).__name__,
            "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "updates": int(ms.size),
            "status": run.status, "fell_at": run.fell_at}


def machine_loop_ms(n: int = 1_000_000) -> float:
    """Wall time [ms] of a fixed pure-Python loop (``n`` multiply-adds): the machine's speed at the
    moment, printed before and after the timings so that runs on other machines, or on this one when
    it runs slower, can be compared (on a shared host it varies by up to 2x from minute to minute)."""
    t0 = time.perf_counter()
    acc = 0
    for i in range(n):
        acc += i * i
    return 1e3 * (time.perf_counter() - t0)


def variants(robot: str, plant: str, speed: float) -> dict:
    """The controllers ``--replay`` times: the defaults (the compiled discretization, its Jacobian
    sweep on two threads, the line search's step memory, a 0.3 s horizon), the sweep on one thread,
    the line search without step memory (a full first step, then the interpolated one), a 0.5 s
    horizon, and the Python discretization."""
    made = {"defaults": legged_setup(robot, "trot", plant, speed=speed).controller}
    one = legged_setup(robot, "trot", plant, speed=speed).controller
    one.problem.discretization.threads = 1
    made["sweep on 1 thread"] = one
    legged = load_legged(robot)
    no_memory = task_settings(legged, "trot", speed).with_(step_memory=False, grow_ratio=0.0)
    made["no step memory"] = legged_setup(robot, "trot", plant, settings=no_memory).controller
    longer = task_settings(legged, "trot", speed).with_(horizon=0.5)
    made["0.5 s horizon"] = legged_setup(robot, "trot", plant, settings=longer).controller
    # the same controller on the Python discretization (what the trot ran on before legged_steps)
    with mock.patch("nvc_pin.systems.legged.controller.make_contact_euler",
                    lambda robot, dt, modes, schedule, backend: ScheduledContactEuler(robot, dt, modes, schedule)):
        made["python discretization"] = legged_setup(robot, "trot", plant, speed=speed).controller
    return made


def replay(robot: str, plant: str, speed: float, duration: float) -> dict:
    """Median wall and CPU time [ms] per update of each of :func:`variants` on the states of one run
    of the defaults (see the module)."""
    s = legged_setup(robot, "trot", plant, speed=speed)
    run = run_legged(s.legged, s.controller, s.plant, duration)
    made = variants(robot, plant, speed)
    wall = {k: [] for k in made}
    cpu = {k: [] for k in made}
    for t, x in zip(run.t[:-1], run.X[:-1]):
        for name, c in made.items():
            w0, c0 = time.perf_counter(), time.process_time()
            c(t, x)
            wall[name].append(time.perf_counter() - w0)
            cpu[name].append(time.process_time() - c0)
    return {name: (1e3 * np.median(wall[name]), 1e3 * np.median(cpu[name]), len(wall[name])) for name in made}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="go1")
    ap.add_argument("--plant", default="mujoco")
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--backends", nargs="+", default=["python", "auto"])
    ap.add_argument("--replay", action="store_true", help="time both on one run's states, alternately")
    a = ap.parse_args()
    if a.replay:
        load, before = os.getloadavg()[0], machine_loop_ms()
        rows = replay(a.robot, a.plant, a.speed, a.duration)
        after = machine_loop_ms()
        base = rows["defaults"][0]
        print(f"{a.robot} trot at {a.speed} m/s on {a.plant}, one run's states replayed to each controller in turn "
              f"({next(iter(rows.values()))[2]} updates, load {load:.2f} before)")
        print(f"| controller | median wall [ms] | median CPU [ms] | wall / defaults' |\n|---|---|---|---|")
        for name, (w, c, n) in rows.items():
            print(f"| {name} | {w:.2f} | {c:.2f} | {w / base:.2f} |", flush=True)
        print(f"| baseline: a fixed Python loop, before / after | {before:.0f} / {after:.0f} | | |")
        return
    for backend in a.backends:
        load = os.getloadavg()[0]
        r = measure(a.robot, backend, a.plant, a.speed, a.duration)
        fell = "" if r["fell_at"] is None else f" at {r['fell_at']:.2f} s"
        print(f"{a.robot} trot {a.speed} m/s on {a.plant}, backend {backend} ({r['disc']}): median "
              f"{r['median_ms']:.1f} ms, p90 {r['p90_ms']:.1f} ms over {r['updates']} updates, {r['status']}{fell}, "
              f"load {load:.2f}", flush=True)


if __name__ == "__main__":
    main()
