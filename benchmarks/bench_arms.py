"""Every fixed-base arm of example-robot-data reaches a goal with the defaults of ``nvc_pin.systems.reach``.

The arms are found by scanning the installed example-robot-data robots folder
(:func:`nvc_pin.model.catalogue.fixed_base_arms`: only revolute, continuous and prismatic joints, a serial
chain of at least three rotations from the root, then at most finger branches of two joints;
the flying arms, which example-robot-data loads with a free-flyer, are left out). Each arm,
all joints actuated (grippers included), starts at its neutral posture moved a margin inside
the position limits and goes to the goal 0.4 rad away on every joint (prismatic: 0.04 m; the
other sign where +0.4 leaves the limits; :func:`nvc_pin.systems.reach.offset_goal`), on each plant:
``rk4`` (Pinocchio's model by RK4, 5 substeps per period: the CLI's default, not the controller's
own model) and ``mujoco`` (MuJoCo 1 ms RK4 on the same URDF).

"Reached": from ``t_goal`` to the end of the run every joint error < 0.02 rad (2 mm) and every
speed < 0.1 rad/s (10 mm/s), without divergence. "Real time": the median controller time per
control step (wall clock, as :func:`nvc_pin.sim.closed_loop` records it) below the control period; the
median CPU time of the controller's calls and the load average are printed beside it, since on a
shared machine the wall time includes the time other processes held the core. One process, one
arm at a time.

Each arm runs on each backend of NVC's update (``--backends``, default both): ``compiled`` (the
whole update in one compiled call) and ``python`` (the Python loop on the Python twin of the
closed-loop rollout, the reference); the last lines give, per arm and plant, the compiled median
compute per step over the Python one, both measured in this run.

Run: ``python benchmarks/bench_arms.py [--plants rk4,mujoco] [--backends compiled,python] [--duration 6]
[--arms ur5,panda] [--json F]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time

import numpy as np

from nvc_pin import Robot, simulate
from nvc_pin.model.catalogue import fixed_base_arms
from nvc_pin.sim.plants import PlantSpec
from nvc_pin.systems.reach import offset_goal, reach_outcome, reach_problem, start_posture


class CpuTimed:
    """A controller whose calls also record this process's CPU time [s] (``cpu``): on a shared
    machine the wall time of a step includes the time other processes held the core."""

    def __init__(self, controller):
        self._controller = controller
        self.cpu: list[float] = []

    def __getattr__(self, name):
        return getattr(self._controller, name)

    def __call__(self, t, x):
        t0 = time.process_time()
        u = self._controller(t, x)
        self.cpu.append(time.process_time() - t0)
        return u


def measure(name: str, path: str, plant: str, duration: float, offset: float, backend: str) -> dict:
    """One arm on one plant and backend: the reach's outcome, settings and compute per step (wall and CPU)."""
    robot = Robot.from_urdf(path, load_visuals=False, name=name)
    q0 = start_posture(robot)
    t0 = time.perf_counter()
    reach = reach_problem(robot, offset_goal(robot, q0, offset), q0)
    ctl = CpuTimed(reach.controller(backend=backend))
    result = simulate(ctl, reach.x_start, duration, plant=PlantSpec(kind=plant).build(robot, reach.problem.dt))
    s, o, ms = reach.settings, reach_outcome(result, reach.x_goal), result.compute_ms()
    cpu_ms = 1e3 * float(np.median(ctl.cpu))
    return {
        "arm": name, "urdf": path, "plant": plant, "backend": ctl.backend, "nv": robot.nv, "nu": robot.nu, "dt_ms": s.dt * 1e3,
        "horizon_s": s.horizon, "bandwidth": s.bandwidth, "fastest_mode": s.fastest_mode,
        "fastest_where": s.fastest_where, **o.as_dict(), "compute_ms_median": ms["median"], "compute_ms_p90": ms["p90"],
        "cpu_ms_median": cpu_ms, "realtime": ms["median"] < s.dt * 1e3, "realtime_cpu": cpu_ms < s.dt * 1e3,
        "wall_s": time.perf_counter() - t0, "load_average": os.getloadavg()[0], "settings": s.as_dict(),
    }


def _fmt(r: dict) -> str:
    t = f"{r['time_to_goal']:.2f}" if r["time_to_goal"] is not None else "-"
    return (f"{r['arm']:16s} {r['plant']:7s} {r['backend']:8s} {r['nv']:3d} {r['dt_ms']:5.0f} {r['horizon_s']:5.2f} {r['bandwidth']:5.2f} "
            f"{r['fastest_mode']:6.1f} {'yes' if r['reached'] else 'NO':>4s} {t:>6s} {r['final_position_error']:8.1e} "
            f"{r['max_limit_violation']:6.3f} {r['compute_ms_median']:6.2f} {r['compute_ms_p90']:6.2f} "
            f"{r['cpu_ms_median']:6.2f} {'yes' if r['realtime'] else 'NO':>4s} {r['load_average']:5.1f}")


def _ratios(rows: list[dict]) -> dict[tuple[str, str], float]:
    """Per (arm, plant) measured on both backends: the compiled median compute over the Python one."""
    by = {(r["arm"], r["plant"], r["backend"]): r["compute_ms_median"] for r in rows}
    return {(a, p): by[a, p, "compiled"] / by[a, p, "python"] for a, p, b in by
            if b == "compiled" and (a, p, "python") in by}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", default="rk4,mujoco", help="comma-separated plant kinds (default rk4,mujoco)")
    ap.add_argument("--backends", default="compiled,python",
                    help="comma-separated NVC backends, compiled and/or python (default both)")
    ap.add_argument("--duration", type=float, default=6.0, help="simulated time per reach [s]")
    ap.add_argument("--offset", type=float, default=0.4, help="goal offset on every joint [rad]")
    ap.add_argument("--arms", default=None, help="comma-separated arm names (default: every arm found)")
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args()
    arms = fixed_base_arms()
    if args.arms:
        wanted = args.arms.split(",")
        unknown = sorted(set(wanted) - {n for n, _ in arms})
        if unknown:
            print(f"unknown arms {unknown}; found: {', '.join(n for n, _ in arms)}", file=sys.stderr)
            return 2
        arms = [(n, p) for n, p in arms if n in wanted]
    plants = [p for p in args.plants.split(",") if p]
    backends = [b for b in args.backends.split(",") if b]
    if not backends or set(backends) - {"compiled", "python"}:
        print(f"--backends {args.backends!r}: expected compiled and/or python", file=sys.stderr)
        return 2
    print(f"{len(arms)} fixed-base arms: {', '.join(n for n, _ in arms)}")
    print(f"{'arm':16s} {'plant':7s} {'backend':8s} {'nv':>3s} {'dt':>5s} {'T':>5s} {'omega':>5s} {'fast':>6s} {'ok':>4s} "
          f"{'t_goal':>6s} {'err_end':>8s} {'limit':>6s} {'ms_med':>6s} {'ms_p90':>6s} {'cpu':>6s} {'rt':>4s} {'load':>5s}")
    print(f"{'':16s} {'':7s} {'':8s} {'':3s} {'[ms]':>5s} {'[s]':>5s} {'rad/s':>5s} {'rad/s':>6s} {'':4s} {'[s]':>6s} "
          f"{'[rad]':>8s} {'[rad]':>6s} {'wall':>6s} {'wall':>6s} {'[ms]':>6s}")
    rows = []
    for name, path in arms:
        for plant in plants:
            for backend in backends:
                rows.append(measure(name, path, plant, args.duration, args.offset, backend))
                print(_fmt(rows[-1]), flush=True)
    for plant, backend in ((p, b) for p in plants for b in backends):
        mine = [r for r in rows if r["plant"] == plant and r["backend"] == backend]
        print(f"{plant} {backend}: reached {sum(r['reached'] for r in mine)}/{len(mine)}, real time {sum(r['realtime'] for r in mine)}"
              f"/{len(mine)} by wall time, {sum(r['realtime_cpu'] for r in mine)}/{len(mine)} by CPU time, slowest "
              f"t_goal {max((r['time_to_goal'] or float('inf')) for r in mine):.2f} s")
    ratios = _ratios(rows)
    for (arm, plant), ratio in ratios.items():
        print(f"compiled / python median compute: {arm} {plant} {ratio:.3f}")
    if ratios:
        print(f"compiled / python median compute, worst {max(ratios.values()):.3f}, median "
              f"{float(np.median(list(ratios.values()))):.3f} over {len(ratios)} arm-plant pairs")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": platform.node(),
                       "python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                       "duration": args.duration, "offset": args.offset,
                       "rows": rows}, fh, indent=1)
    compiled = [r for r in rows if r["backend"] == "compiled"]
    ok = all(r["reached"] for r in rows) and all(r["realtime"] for r in compiled)
    return 0 if ok and all(v <= 1 / 3 for v in ratios.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
