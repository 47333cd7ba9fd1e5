"""``nvc-pin run biped`` and ``nvc-pin biped-pushes`` (issue 4): the three-link biped."""

from __future__ import annotations

import json

import numpy as np


def _display_map(run):
    """``to_display_q(t, q)``: undo the relabelling so each drawn leg stays the same leg."""
    times = np.array([t for t, _ in run.impacts])

    def to_display_q(t, q):
        q = np.array(q, dtype=float)
        if np.count_nonzero(times <= t + 1e-12) % 2 == 1:
            q[[2, 3]] = q[[3, 2]]
        return q

    return to_display_q


def _run_biped(args) -> int:
    from .biped_experiments import BipedParams, run_biped

    params = BipedParams(horizon=args.horizon, gamma=args.gamma)
    run, summary = run_biped(
        args.duration, torso_kick=args.torso_kick, every=args.every, params=params,
        progress=not args.quiet, out_prefix=None,
    )
    from . import biped
    from .biped_experiments import plot_phases
    from .cli import write_outputs

    robot = biped.make_robot(u_max=params.u_max) if (args.html or args.meshcat) else None
    write_outputs(args, run, summary, to_display_q=_display_map(run), robot=robot, plot=plot_phases)
    if not args.quiet:
        ms = summary.get("compute_ms_per_step", {})
        print(f"nvc-pin: biped, NVC T = {params.horizon} s, {args.duration:g} s from standing at rest")
        print(f"  fell          : {summary['fell']} ({run.status})")
        print(f"  steps         : {summary['steps']}, distance {summary['distance']:.2f} m, "
              f"mean speed {summary['mean_speed']:.3f} m/s")
        if ms:
            print(f"  compute/step  : median {ms['median']:.2f} ms, p90 {ms['p90']:.2f} ms")
        print(f"  realtime x    : {summary['realtime_factor']:.2f} (controller, wall); whole loop "
              f"{summary['realtime_factor_with_plant']:.2f} wall, {summary['realtime_factor_cpu_with_plant']:.2f} CPU")
    return 1 if summary["fell"] else 0


def _pushes(args) -> int:
    from .biped_experiments import BipedParams, biped_pushes

    res = biped_pushes(
        BipedParams(horizon=args.horizon), phases=args.phases, settle=args.settle, f_max=args.f_max, tol=args.tol,
        workers=args.jobs, json_path=args.json, plot_path=args.plot, progress=not args.quiet,
    )
    if not args.quiet:
        print(json.dumps(res, indent=2, default=float)[:4000])
    return 0


def register(sub, run_sub) -> None:
    """Add ``run biped`` and ``biped-pushes``."""
    from .cli import _finite_float, _positive_float, add_output_options

    b = run_sub.add_parser("biped", help="three-link biped: walk from rest (Section V-B)")
    b.add_argument("--duration", type=_positive_float, default=10.0, help="simulated time [s] (default 10)")
    b.add_argument("--horizon", type=_positive_float, default=0.7,
                   help="NVC horizon T [s] (default 0.7; Table II's 1.0 falls within 300 s, see README)")
    b.add_argument("--gamma", type=_positive_float, default=0.1, help="alpha_d = -gamma J (Table II: 0.1)")
    b.add_argument("--torso-kick", type=_finite_float, default=None, help="torso rate jump [rad/s], e.g. -0.15")
    b.add_argument("--every", type=_positive_float, default=None, help="kick period [s], e.g. 8")
    add_output_options(b)
    b.set_defaults(func=_run_biped)

    p = sub.add_parser("biped-pushes", help="largest torso force pulses tolerated over the gait cycle (Fig. 8)")
    p.add_argument("--phases", type=int, default=10, help="phases of the cycle (default 10)")
    p.add_argument("--settle", type=_positive_float, default=20.0, help="walk this long first [s]")
    p.add_argument("--f-max", type=_positive_float, default=1500.0, help="bisection upper bound [N]")
    p.add_argument("--tol", type=_positive_float, default=10.0, help="bisection tolerance [N]")
    p.add_argument("--horizon", type=_positive_float, default=0.7, help="NVC horizon T [s]")
    p.add_argument("--jobs", type=int, default=1, help="parallel workers")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--plot", metavar="FILE")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_pushes)
