"""``nvc-pin legged NAME`` (a quadruped stands or trots under NVC) and ``nvc-pin legged-pushes NAME`` (the push map).

    nvc-pin legged solo12 --task stand --duration 30 --random-pushes 5 --push-mg 0.25
    nvc-pin legged go1 --task trot --speed 0.3 --plant mujoco --base-mass 1.1 --html go1.html
    nvc-pin legged-pushes solo12 --directions 8
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from .arguments import count, finite_float, positive_float


def _push(text: str):
    from ..systems.legged.run import Push

    try:
        t, fx, fy = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected T,FX,FY (time [s], force [N] in x and y)") from None
    if not (np.isfinite([t, fx, fy]).all() and t >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a time >= 0 [s] and finite forces [N]")
    return Push(t, (fx, fy, 0.0))


def _summary(setup, run, args) -> dict:
    ms = 1e3 * run.compute
    rest = run.rest_errors(setup.legged)
    wall = float(np.sum(run.compute))
    out = {"robot": setup.legged.name, "task": setup.task, "plant": args.plant, "base_mass": args.base_mass,
           "duration": float(run.t[-1]), "fell": run.fell, "fell_at": run.fell_at,
           "mean_speed": run.mean_speed(min(2.0, 0.5 * run.t[-1])),
           "rest": rest, "update_ms": {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90))},
           "controller_realtime_factor": float(run.t[-1] / wall) if wall > 0 else None,
           "pushes": [{"time": p.time, "force": list(p.force), "duration": p.duration} for p in run.pushes],
           "setup": setup.describe()}
    return out


def _run(args) -> int:
    from ..experiments.legged.pushes import random_pushes
    from ..experiments.legged.setup import legged_setup
    from ..systems.legged.run import run_legged

    setup = legged_setup(args.name, args.task, args.plant, speed=args.speed, base_mass=args.base_mass,
                         visuals=bool(args.html or args.meshcat))
    pushes = list(args.push or [])
    if args.random_pushes:
        rng = np.random.default_rng(args.seed)
        pushes += random_pushes(args.duration, args.random_pushes, args.push_mg * setup.legged.weight, rng)
    run = run_legged(setup.legged, setup.controller, setup.plant, args.duration, pushes=pushes,
                     torque_rate=not args.hold)
    summary = _summary(setup, run, args)
    if args.json:
        from ..experiments.provenance import stamp

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(stamp(summary), fh, indent=2, default=float)
    if args.html or args.meshcat:
        from .. import viz
        from ..experiments.legged.display import legged_markers

        markers = legged_markers(run, setup.legged.weight)
        qs = run.X[:, : setup.legged.robot.nq]
        if args.html:
            viz.record_html(setup.legged.robot, run.t, qs, args.html, markers=markers)
        if args.meshcat:
            viz.play_live(setup.legged.robot, run.t, qs, loop=False, markers=markers)
    if args.plot:
        from ..experiments.legged.display import plot_legged

        plot_legged(run, setup.legged, args.plot)
    if not args.quiet:
        r, ms = summary["rest"], summary["update_ms"]
        print(f"nvc-pin: {args.name} {args.task} on {args.plant} (base mass x {args.base_mass:g}), "
              f"{run.t[-1]:.2f} of {args.duration:g} s, {len(pushes)} pushes")
        print(f"  fell          : {run.fell}" + (f" at {run.fell_at:.2f} s" if run.fell else ""))
        if args.task == "trot":
            print(f"  mean speed    : {summary['mean_speed']:.3f} m/s (commanded {setup.controller_settings.speed:g})")
        slide = f", foot slide <= {1e3 * r['slide']:.1f} mm (whole run)" if args.task == "stand" else ""
        print(f"  last 1 s      : base height error <= {1e3 * r['height']:.1f} mm, tilt <= {r['tilt']:.2f} deg{slide}")
        print(f"  update        : median {ms['median']:.1f} ms, p90 {ms['p90']:.1f} ms "
              f"(period {1e3 * setup.controller.period:g} ms)")
    return 1 if run.fell else 0


def _pushes(args) -> int:
    from ..experiments.legged.pushes import push_map

    rows = push_map(args.name, args.plant, args.directions, start=args.start, resolution=args.resolution,
                    limit=args.limit, jobs=args.jobs, base_mass=args.base_mass)
    if args.json:
        from ..experiments.provenance import stamp

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(stamp({"robot": args.name, "plant": args.plant, "push_s": 0.1, "map": rows}), fh, indent=2)
    if not args.quiet:
        print(f"nvc-pin: {args.name} standing on {args.plant}, largest tolerated 0.1 s base push per direction")
        print("  | direction [deg] | largest [m g] | largest [N] |")
        print("  |---|---|---|")
        for row in rows:
            print(f"  | {row['angle_deg']:g} | {row['largest_mg']:.2f} | {row['largest_N']:.1f} |")
    return 0


def register(sub, run_sub) -> None:
    """Add ``legged`` and ``legged-pushes``."""
    from ..experiments.legged.setup import PLANTS
    from ..systems.legged.controller import TASKS
    from ..systems.legged.robots import quadrupeds
    from .main import add_output_options

    p = sub.add_parser("legged", help="a quadruped of example-robot-data stands or trots under NVC")
    p.add_argument("name", choices=quadrupeds(), metavar="NAME", help=f"one of {', '.join(quadrupeds())}")
    p.add_argument("--task", choices=TASKS, default="stand", help="stand (default) or trot")
    p.add_argument("--plant", choices=PLANTS, default="mujoco", help="mujoco (default) or rk4")
    p.add_argument("--duration", type=positive_float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--speed", type=finite_float, default=None, help="trot: commanded forward speed [m/s] (0.2)")
    p.add_argument("--base-mass", type=positive_float, default=1.0, metavar="F", help="the plant's base x F")
    p.add_argument("--push", type=_push, action="append", metavar="T,FX,FY",
                   help="a 0.1 s base push at T [s] of (FX, FY) [N]; repeat for more")
    p.add_argument("--random-pushes", type=count(0), default=0, metavar="N", help="N pushes at random times")
    p.add_argument("--push-mg", type=positive_float, default=0.25, help="random pushes' force [m g] (0.25)")
    p.add_argument("--seed", type=count(0), default=0, help="seed of the random pushes")
    p.add_argument("--hold", action="store_true", help="hold each update's torque (no feedback between updates)")
    add_output_options(p)
    p.set_defaults(func=_run)

    m = sub.add_parser("legged-pushes", help="push map of a standing quadruped (largest push per direction)")
    m.add_argument("name", choices=quadrupeds(), metavar="NAME", help=f"one of {', '.join(quadrupeds())}")
    m.add_argument("--plant", choices=PLANTS, default="mujoco")
    m.add_argument("--directions", type=count(1), default=8, help="directions (default 8)")
    m.add_argument("--start", type=positive_float, default=0.25, help="first magnitude [m g] (doubled until a fall)")
    m.add_argument("--resolution", type=positive_float, default=0.05, help="bisection to this [m g]")
    m.add_argument("--limit", type=positive_float, default=8.0, help="largest magnitude tried [m g]")
    m.add_argument("--base-mass", type=positive_float, default=1.0, metavar="F")
    m.add_argument("--jobs", type=count(1), default=2)
    m.add_argument("--json", metavar="FILE")
    m.add_argument("--quiet", action="store_true")
    m.set_defaults(func=_pushes)
