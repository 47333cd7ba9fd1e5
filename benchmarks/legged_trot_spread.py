"""How much one trot says: N walks of a quadruped's trot on MuJoCo from starts that differ by a tiny
offset of the base's lateral rate (start i: +i x 1 mm/s), each up to ``--duration`` seconds.

Prints, per start, how long it trotted and its mean forward speed (after the first 2 s; ``nan`` for
a fall), then how many of the N trotted the whole run. Runs from the repository root::

    python benchmarks/legged_trot_spread.py [--robot go1] [--speed 0.3] [--base-mass 1.1] [--starts 4] [--duration 30]
        [--set double=0.1 --set feedback_weight=1 ...] [--weight terminal=10 ...]

``--set FIELD=VALUE`` changes one field of the trot's default settings
(:func:`~nvc_pin.experiments.legged.setup.task_settings`, a
:class:`~nvc_pin.systems.legged.controller.LeggedSettings`): an ablation of one choice.
"""

from __future__ import annotations

import argparse

from joblib import Parallel, delayed

from nvc_pin.experiments.legged.setup import legged_setup, task_settings
from nvc_pin.systems.legged.robots import load_legged, quadrupeds
from nvc_pin.systems.legged.run import run_legged


def setting(text: str) -> tuple[str, object]:
    """``FIELD=VALUE`` of ``--set``: the value as a bool, an int or a float."""
    field, _, value = text.partition("=")
    if value in ("true", "false"):
        return field, value == "true"
    return field, int(value) if value.isdigit() else float(value)


def trial(robot: str, speed: float, base_mass: float, duration: float, i: int, changes: dict,
          weights: dict) -> tuple[float, float]:
    """``(time trotted [s], mean speed [m/s] or nan)`` of start ``i``."""
    settings = task_settings(load_legged(robot), "trot", speed).with_(**changes)
    s = legged_setup(robot, "trot", "mujoco", base_mass=base_mass, settings=settings, weights=weights or None)
    x0 = s.legged.x_stand.copy()
    x0[s.legged.robot.nq + 1] += 1e-3 * i
    run = run_legged(s.legged, s.controller, s.plant, duration, x0=x0)
    return (run.fell_at if run.fell else duration), (float("nan") if run.fell else run.mean_speed(2.0))


def main(argv=None) -> list[tuple[float, float]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=quadrupeds(), default="go1")
    ap.add_argument("--speed", type=float, default=0.3, help="commanded speed [m/s] (default 0.3)")
    ap.add_argument("--base-mass", type=float, default=1.0, help="the plant's base x F (default 1)")
    ap.add_argument("--starts", type=int, default=4, help="number of starts (default 4)")
    ap.add_argument("--duration", type=float, default=30.0, help="each run [s] (default 30)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", type=setting, action="append", default=[], metavar="FIELD=VALUE",
                    help="change one trot setting (repeat for more)")
    ap.add_argument("--weight", type=setting, action="append", default=[], metavar="FIELD=VALUE",
                    help="change one weight of the trot's cost (repeat for more)")
    ap.add_argument("--first", type=int, default=0, help="index of the first start (default 0)")
    args = ap.parse_args(argv)
    changes, weights = dict(args.set), dict(args.weight)
    starts = range(args.first, args.first + args.starts)
    rows = Parallel(n_jobs=args.jobs)(delayed(trial)(args.robot, args.speed, args.base_mass, args.duration, i, changes,
                                                     weights) for i in starts)
    print(f"{args.robot} trot at {args.speed:g} m/s, base mass x {args.base_mass:g}, {args.duration:g} s runs, "
          f"changes {changes or 'none'}, weights {weights or 'the defaults'}")
    print("| start | trotted [s] | mean speed [m/s] |")
    print("|---|---|---|")
    for i, (t, v) in zip(starts, rows):
        print(f"| {i} | {t:.2f} | {v:.3f} |")
    done = sum(t >= args.duration for t, _ in rows)
    print(f"{done} of {args.starts} trotted {args.duration:g} s")
    return rows


if __name__ == "__main__":
    main()
