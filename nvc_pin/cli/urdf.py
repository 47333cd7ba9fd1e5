"""``nvc-pin urdf PATH_OR_NAME``: drive any fixed-base URDF to a goal posture with NVC, on the plant of
:mod:`nvc_pin.cli.plant`'s options (default RK4 with 5 substeps per period, not the controller's model).

The settings come from the model (:func:`nvc_pin.systems.reach.reach_problem`: weights in acceleration
units, the bandwidth from the effort limits, the step from the fastest mode, the robust NVC on the
pre-stabilised rollout with an LQR terminal value) and are printed with the reason for each;
``--dt``, ``--horizon``, ``--bandwidth`` and ``--u-max`` override them. The goal is ``--goal-q``,
by default every actuated joint 0.4 rad (prismatic 0.04 m) from the start inside the limits
(:func:`nvc_pin.systems.reach.offset_goal`), the unactuated ones where they start; one outside the joint limits is an error naming the joint. ``--sweep-goals K --seed S`` reaches K random goals instead
(every joint ``U(0.4, 0.8)`` rad from the start with a random sign, clipped a margin inside the
limits; ``--sweep-low``, ``--sweep-high``) and reports the fraction reached, the times to reach,
the largest final error and the compute per step. Exit status 0 when every goal is reached.

With ``--target-frame``, ``--target-pose``, ``--track`` or ``--sweep-targets`` the task is the tool
frame's pose instead (:mod:`nvc_pin.cli.arm`).
"""

from __future__ import annotations

import json
import os

import numpy as np


def _load(name_or_path: str, actuated, floating: bool):
    from ..model.catalogue import EXAMPLE_ROBOTS, bundled_robot_names, project_urdf
    from ..model.robot import Robot

    if os.path.isfile(name_or_path):
        return Robot.from_urdf(name_or_path, actuated, floating_base=floating)
    if name_or_path in bundled_robot_names():
        return Robot.from_urdf(project_urdf(name_or_path), actuated, floating_base=floating)
    if name_or_path in EXAMPLE_ROBOTS:
        return Robot.from_example_robot_data(name_or_path, actuated)
    from ..exceptions import RobotNotFound

    raise RobotNotFound(name_or_path, list(bundled_robot_names()) + list(EXAMPLE_ROBOTS) + ["<a URDF file path>"])


def _parse_floats(text: str | None, what: str):
    if text is None:
        return None
    from ..exceptions import InvalidParameter

    try:
        vals = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise InvalidParameter(what, text, "comma-separated numbers") from None
    if not vals or not all(np.isfinite(vals)):
        raise InvalidParameter(what, text, "finite numbers")
    return np.array(vals)


def _settings(args) -> dict:
    out = {}
    for key in ("dt", "horizon", "bandwidth", "u_max"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    if args.no_generated:
        out["generated"] = False
    return out


def _header(robot, reach) -> None:
    print(f"nvc-pin urdf {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu} inputs={list(robot.input_names)}")
    print("  defaults, chosen from the model:")
    for line in reach.settings.describe().splitlines():
        print(f"    {line}")


def _sweep(args, robot, spec) -> int:
    from ..systems.reach import random_goals, reach_problem, start_posture, sweep_goals
    from ..systems.reach.postures import configuration

    q0 = start_posture(robot) if args.start_q is None else configuration(robot, _parse_floats(args.start_q, "--start-q"),
                                                                          "--start-q")
    if not args.quiet:
        first = random_goals(robot, q0, 1, args.seed, args.sweep_low, args.sweep_high)[0]
        _header(robot, reach_problem(robot, first, q0, **_settings(args)))
        print(f"  sweep: {args.sweep_goals} goals, every joint U({args.sweep_low:g}, {args.sweep_high:g}) rad from the "
              f"start with a random sign, clipped inside the limits (seed {args.seed})")
    s = sweep_goals(robot, args.sweep_goals, args.seed, low=args.sweep_low, high=args.sweep_high,
                    duration=args.duration, plant=spec, start_q=q0, tol=args.tol, velocity_tol=args.velocity_tol,
                    **_settings(args))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(s, fh, indent=2, default=float)
    if not args.quiet:
        for i, r in enumerate(s["runs"]):
            t = f"{r['time_to_goal']:.2f} s" if r["reached"] else "-"
            print(f"  goal {i:3d}: {'reached' if r['reached'] else 'NOT reached'} {t:>8s}, final error "
                  f"{r['final_position_error']:.2e} rad, limit excursion {r['max_limit_violation']:.3f}, compute "
                  f"{r['compute_ms_median']:.2f} ms/step ({r['status']})")
        tt = s["time_to_goal"]
        med = "-" if tt["median"] is None else f"{tt['median']:.2f} s"
        worst = "-" if tt["max"] is None else f"{tt['max']:.2f} s"
        ms = s["compute_ms_per_step"]
        print(f"  result: reached {s['reached']}/{s['count']} ({100 * s['fraction_reached']:.0f} %), time to goal median "
              f"{med}, max {worst}; largest final error {s['final_position_error_max']:.2e} rad; compute/step median "
              f"{ms['median']:.2f} ms, p90 {ms['p90']:.2f} ms")
    elif args.json is None:
        print(json.dumps({"reached": s["reached"], "count": s["count"], "fraction_reached": s["fraction_reached"]}))
    return 0 if s["reached"] == s["count"] else 1


def _default_goal(robot, q0):
    """The goal without ``--goal-q``: every actuated joint 0.4 rad (prismatic 0.04 m) from ``q0``
    inside the limits (:func:`~nvc_pin.systems.reach.offset_goal`); the unactuated ones stay at ``q0``
    (an offset there is not a posture the motors can hold)."""
    from ..systems.reach import offset_goal

    goal = offset_goal(robot, q0)
    actuated = np.abs(robot.actuation).sum(axis=1) > 0
    for j in list(robot.model.joints)[1:]:
        if not actuated[j.idx_v: j.idx_v + j.nv].any():
            goal[j.idx_q: j.idx_q + j.nq] = q0[j.idx_q: j.idx_q + j.nq]
    return goal


def _run(args) -> int:
    from ..sim.plants.record import format_plant
    from ..systems.reach import check_within_limits, configuration, reach_problem, run_reach, start_posture
    from .plant import plant_spec

    actuated = [s for s in args.actuated.split(",") if s] if args.actuated else None
    robot = _load(args.robot, actuated, args.floating_base)
    spec = plant_spec(args)
    from . import arm

    if arm.wants_tool_task(args):
        return arm.run(args, robot, spec)
    if args.sweep_goals:
        return _sweep(args, robot, spec)
    goal = _parse_floats(args.goal_q, "--goal-q")
    start = _parse_floats(args.start_q, "--start-q")
    q0 = None if start is None else configuration(robot, start, "--start-q")
    if q0 is not None:
        check_within_limits(robot, q0, "--start-q")
    qg = _default_goal(robot, start_posture(robot) if q0 is None else q0) if goal is None else \
        configuration(robot, goal, "--goal-q")
    check_within_limits(robot, qg, "--goal-q")
    reach = reach_problem(robot, qg, q0, **_settings(args))
    if not args.quiet:
        _header(robot, reach)
    run = run_reach(robot, qg, q0, duration=args.duration, plant=spec, tol=args.tol, velocity_tol=args.velocity_tol,
                    progress=not args.quiet, reach=reach)
    summary = run.summary()
    o = run.outcome
    markers = None
    if args.html or args.meshcat:
        from ..viz import Markers

        markers = Markers(goal_q=reach.x_goal[: robot.nq])
    from .main import write_outputs

    write_outputs(args, run.result, summary, markers=markers)
    if not args.quiet:
        ms = summary["compute_ms_per_step"]
        when = f" at {o.time_to_goal:.2f} s" if o.reached else ""
        print(f"  plant: {format_plant(summary['plant'])}")
        print(f"  result: {'REACHED' if o.reached else 'NOT reached'} the goal{when}: final position error "
              f"{o.final_position_error:.2e}, velocity {o.final_velocity:.2e}, largest limit excursion "
              f"{o.max_limit_violation:.3f} ({o.status})")
        print(f"  compute/step median {ms['median']:.2f} ms (period {1e3 * reach.problem.dt:g} ms), "
              f"realtime x {summary['realtime_factor']:.2f}")
    if args.json is None and args.quiet:
        print(json.dumps({"reached": o.reached, "time_to_goal": o.time_to_goal,
                          "final_position_error": o.final_position_error}))
    return 0 if o.reached else 1


def register(sub, run_sub) -> None:
    """Add ``urdf``."""
    from ..systems.reach import DURATION, POSITION_TOL, VELOCITY_TOL
    from ..systems.reach.settings import BANDWIDTH, HORIZON_MAX, HORIZON_MIN, HORIZON_SPAN, STEP_CHOICES
    from .arguments import count, positive_float
    from .main import add_output_options
    from .plant import add_plant_options

    p = sub.add_parser("urdf", help="drive any fixed-base URDF (file or example-robot-data name) to a goal posture "
                                    "with NVC, settings chosen from the model")
    p.add_argument("robot", help="a URDF path, a bundled name (cartpole) or an example-robot-data name")
    p.add_argument("--actuated", default=None, help="comma-separated actuated joints, each once (default: all)")
    p.add_argument("--floating-base", action="store_true", help="add a free-flyer base (URDF files; the reach then "
                                                                "reports that it needs a fixed base)")
    p.add_argument("--goal-q", default=None, help="goal: one position per joint [rad or m] (or nq entries); "
                                                  "default: every actuated joint 0.4 rad (prismatic 0.04 m) from "
                                                  "the start, inside the limits")
    p.add_argument("--start-q", default=None, help="start, same form; default neutral, moved inside the limits")
    p.add_argument("--duration", type=positive_float, default=DURATION,
                   help=f"simulated time [s] (default {DURATION:g})")
    p.add_argument("--dt", type=positive_float, default=None,
                   help=f"control period = model step [s] (default: the largest of {list(STEP_CHOICES)} that "
                        "resolves the fastest mode)")
    p.add_argument("--horizon", type=positive_float, default=None,
                   help=f"NVC horizon T [s] (default: {HORIZON_SPAN:g} / bandwidth within [{HORIZON_MIN:g}, "
                        f"{HORIZON_MAX:g}])")
    p.add_argument("--bandwidth", type=positive_float, default=None,
                   help=f"closed-loop natural frequency [rad/s] (default: {BANDWIDTH:g}, lowered by the effort limits)")
    p.add_argument("--u-max", type=positive_float, default=None,
                   help="one limit for every input (default: URDF efforts)")
    p.add_argument("--no-generated", action="store_true", help="do not compile the model's generated step")
    p.add_argument("--tol", type=positive_float, default=POSITION_TOL,
                   help=f"reached: every joint error below this [rad] (prismatic: x 0.1 m) (default {POSITION_TOL:g})")
    p.add_argument("--velocity-tol", type=positive_float, default=VELOCITY_TOL,
                   help=f"reached: every joint speed below this [rad/s] (default {VELOCITY_TOL:g})")
    p.add_argument("--sweep-goals", type=count(1), default=None, metavar="K",
                   help="reach K random goals instead of --goal-q (only --json is written)")
    p.add_argument("--seed", type=count(0), default=0, help="seed of --sweep-goals and --sweep-targets (default 0)")
    p.add_argument("--sweep-low", type=positive_float, default=0.4, help="smallest random offset [rad] (default 0.4)")
    p.add_argument("--sweep-high", type=positive_float, default=0.8, help="largest random offset [rad] (default 0.8)")
    from .arm import add_options as add_tool_options

    add_tool_options(p)
    add_plant_options(p)
    add_output_options(p)
    p.set_defaults(func=_run)
