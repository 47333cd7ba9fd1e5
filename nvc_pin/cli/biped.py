"""``nvc-pin run biped``, ``nvc-pin biped-starts`` and ``nvc-pin biped-pushes``: the three-link biped."""

from __future__ import annotations

import json

import numpy as np

from .arguments import add_file_options, count, finite_float, nonnegative_float, positive_float


def _display_map(run):
    """``to_display_q(t, q)``: undo the relabelling so each drawn leg stays the same leg."""
    times = np.array([t for t, _ in run.events])

    def to_display_q(t, q):
        q = np.array(q, dtype=float)
        if np.count_nonzero(times <= t + 1e-12) % 2 == 1:
            q[[2, 3]] = q[[3, 2]]
        return q

    return to_display_q


def _params(args, **changes):
    """:class:`~nvc_pin.experiments.biped.walk.BipedParams` of the shared options."""
    from ..experiments.biped.walk import BipedParams

    nvc = BipedParams().nvc.replace(gamma=args.gamma, iterations=args.iterations)
    kw = {"horizon": args.horizon, "plant": args.plant, "torso_mass_scale": args.torso_mass, "nvc": nvc}
    if getattr(args, "startup", None) is not None:
        kw["startup"] = args.startup
    if getattr(args, "backward_steps", None) is not None:
        kw["backward_steps"] = args.backward_steps == "on"
    kw.update(changes)
    return BipedParams(**kw)


def _run_biped(args) -> int:
    from ..experiments.biped.walk import plot_phases, run_biped
    from ..systems.biped import model as biped
    from .main import write_outputs

    params = _params(args)
    run, summary = run_biped(
        args.duration, torso_kick=args.torso_kick, every=args.every, params=params,
        progress=not args.quiet, out_prefix=None, torque_rate=args.torque_rate,
    )
    robot = biped.make_robot(u_max=params.u_max) if (args.html or args.meshcat) else None
    write_outputs(args, run, summary, to_display_q=_display_map(run), robot=robot, plot=plot_phases)
    if not args.quiet:
        ms = summary.get("compute_ms_per_step", {})
        plant = summary["plant"]
        print(f"nvc-pin: biped, NVC T = {params.horizon} s, {args.duration:g} s from standing at rest, "
              f"plant {plant['plant']} (torso mass x {params.torso_mass_scale:g})")
        print(f"  fell          : {summary['fell']} ({run.status_text})")
        print(f"  steps         : {summary['steps']}, distance {summary['distance']:.2f} m, "
              f"mean speed {summary['mean_speed']:.3f} m/s")
        if ms:
            print(f"  compute/step  : median {ms['median']:.2f} ms, p90 {ms['p90']:.2f} ms")
        print(f"  realtime x    : {summary['realtime_factor']:.2f} (controller, wall); whole loop "
              f"{summary['realtime_factor_with_plant']:.2f} wall, {summary['realtime_factor_cpu_with_plant']:.2f} CPU")
        if plant["plant"] == "mujoco-biped":
            slip = plant.get("stance_slip_m") or {}
            proj = plant.get("projection") or {}
            print(f"  MuJoCo contact: penetration <= {1e3 * plant['max_penetration_m']:.1f} mm, stance slip "
                  f"median {1e3 * slip.get('median', float('nan')):.1f} mm per step, stance projection p99 "
                  f"{proj.get('p99', float('nan')):.3f}")
    return 1 if summary["fell"] else 0


def _starts(args) -> int:
    from ..experiments.biped.starts import StandingStarts, biped_starts

    starts = StandingStarts(hip_height=tuple(args.hip_height), angle_sigma=args.angle_sigma,
                            rate_sigma=args.rate_sigma, stance_rate_sigma=args.stance_rate_sigma)
    res = biped_starts(args.trials, args.seed, args.duration, _params(args), starts, jobs=args.jobs,
                       json_path=args.json, plot_path=args.plot, progress=not args.quiet)
    if not args.quiet:
        for r in res["runs"]:
            print(f"  start {r['index']:3d}: {'walked' if r['walked'] else 'FELL  '} {r['steps']:4d} steps "
                  f"{r['distance_m']:7.2f} m  xi = {r['xi_rad']:+.3f} rad  ({r['status']})")
        print(f"nvc-pin: {res['walked']} of {res['trials']} standing starts walk {args.duration:g} s "
              f"(seed {args.seed}, {res['wall_time_s']:.0f} s)")
    return 0


def _pushes(args) -> int:
    from ..experiments.biped.pushes import biped_push_map

    res = biped_push_map(
        _params(args, plant="hybrid"), phases=args.phases, df=args.df, f_limit=args.f_limit, settle=args.settle,
        pulse=args.pulse, recover=args.recover, jobs=args.jobs, json_path=args.json, plot_path=args.plot,
        progress=not args.quiet,
    )
    if not args.quiet:
        for r in res["phases"]:
            lo, hi = r["contiguous_range_N"]
            print(f"  phase {r['phase']:.2f}: tolerated {lo:+7.0f} .. {hi:+7.0f} N"
                  + (f" (also {r['isolated_tolerated_N']})" if r["isolated_tolerated_N"] else ""))
        print(json.dumps({k: res[k] for k in ("cycle_period_s", "tolerated_everywhere_N", "simulated_cells",
                                               "compiled", "wall_time_s")}, default=float))
    return 0


def _nvc_options(p) -> None:
    """``--gamma`` and ``--iterations``, their defaults :class:`BipedParams`' NVC settings."""
    from ..experiments.biped.params import BipedParams

    nvc = BipedParams().nvc
    p.add_argument("--gamma", type=positive_float, default=nvc.gamma,
                   help=f"alpha_d = -gamma J (Table II and default: {nvc.gamma})")
    p.add_argument("--iterations", type=count(1), default=nvc.iterations,
                   help=f"Algorithm I iterations per control step (the paper: 1; default {nvc.iterations})")


def _horizon_option(p, help_text: str) -> None:
    """``--horizon``, its default :class:`BipedParams`' (``{}`` in ``help_text`` says it)."""
    from ..experiments.biped.params import BipedParams

    p.add_argument("--horizon", type=positive_float, default=BipedParams.horizon,
                   help=help_text.format(f"{BipedParams.horizon:g}"))


def _shared(p, horizon_help: str) -> None:
    from ..experiments.biped.walk import PLANTS

    _horizon_option(p, horizon_help)
    _nvc_options(p)
    p.add_argument("--plant", choices=PLANTS, default="hybrid",
                   help="hybrid: the hybrid model by RK4, 2 substeps; mujoco: MuJoCo on the URDF with soft point "
                        "feet (default hybrid)")
    p.add_argument("--torso-mass", type=positive_float, default=1.0, metavar="F",
                   help="the plant's torso mass and inertia x F (the controller keeps Table II's; default 1)")


def register(sub, run_sub) -> None:
    """Add ``run biped``, ``biped-starts`` and ``biped-pushes``."""
    from ..experiments.biped.params import STARTUPS
    from .main import add_output_options

    b = run_sub.add_parser("biped", help="three-link biped: walk from rest (Section V-B, Table II)")
    b.add_argument("--duration", type=positive_float, default=10.0, help="simulated time [s] (default 10)")
    _shared(b, "NVC horizon T [s] (Table II and default: {})")
    b.add_argument("--startup", choices=STARTUPS, default="none",
                   help="none: the paper's loop; predict: a start-up kick chosen by prediction (default none)")
    b.add_argument("--backward-steps", choices=("on", "off"), default="off",
                   help="on: the touchdown guard counts a backward step too (model and plant; default off)")
    b.add_argument("--torso-kick", type=finite_float, default=None, help="torso rate jump [rad/s], e.g. -0.15")
    b.add_argument("--every", type=positive_float, default=None, help="kick period [s], e.g. 8")
    b.add_argument("--torque-rate", type=positive_float, default=None, metavar="HZ",
                   help="the controller's law between updates at HZ (e.g. 1000; the plant's steps must give it) "
                        "instead of holding each control over the period")
    add_output_options(b)
    b.set_defaults(func=_run_biped)

    s = sub.add_parser("biped-starts", help="random perturbed standing starts: the fraction that walk")
    s.add_argument("--trials", type=count(1), default=20, help="number of starts (default 20)")
    s.add_argument("--seed", type=count(0), default=0, help="seed; start i draws from [seed, i] (default 0)")
    s.add_argument("--duration", type=positive_float, default=30.0, help="walk of each start [s] (default 30)")
    s.add_argument("--hip-height", type=positive_float, nargs=2, default=(0.995, 1.0), metavar=("LOW", "HIGH"),
                   help="hip height U(LOW, HIGH) [m]: the stance leg's forward lean arccos(h) (default 0.995 1)")
    s.add_argument("--angle-sigma", type=nonnegative_float, default=0.05,
                   help="joint angle errors N(0, s) [rad] (default 0.05)")
    s.add_argument("--rate-sigma", type=nonnegative_float, default=0.2,
                   help="swing-leg and torso rates N(0, s) [rad/s] (default 0.2)")
    s.add_argument("--stance-rate-sigma", type=nonnegative_float, default=None,
                   help="stance-leg rate N(0, s) [rad/s] (= the hip's speed per m; default: --rate-sigma)")
    _shared(s, "NVC horizon T [s] (default {})")
    s.add_argument("--startup", choices=STARTUPS, default="predict",
                   help="start-up plan: predict (default) or none (the paper's loop)")
    s.add_argument("--backward-steps", choices=("on", "off"), default="on",
                   help="on (default): the touchdown guard counts a backward step too, and the start-up "
                        "search tries kicks that step backward (starts that fall backward); off: forward only")
    s.add_argument("--jobs", type=count(1), default=2, help="parallel workers (default 2)")
    add_file_options(s, "write every start's record here", "write the starts' figure (PNG) here")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=_starts)

    p = sub.add_parser("biped-pushes", help="push map: torso pushes over gait phase x force (Fig. 8)")
    p.add_argument("--phases", type=count(1), default=10, help="phases of the cycle (default 10)")
    p.add_argument("--df", type=positive_float, default=50.0, help="force step [N] (default 50)")
    p.add_argument("--f-limit", type=positive_float, default=3000.0, help="largest |F| simulated [N]")
    p.add_argument("--settle", type=positive_float, default=20.0, help="walk this long first [s] (default 20)")
    p.add_argument("--pulse", type=positive_float, default=0.02, help="push duration [s] (paper: 0.02)")
    p.add_argument("--recover", type=positive_float, default=4.0, help="no fall this long after [s] (default 4)")
    _horizon_option(p, "NVC horizon T [s] (default {})")
    _nvc_options(p)
    p.add_argument("--torso-mass", type=positive_float, default=1.0, metavar="F", help="the plant's torso x F")
    p.add_argument("--jobs", type=count(1), default=2, help="parallel workers (default 2)")
    add_file_options(p, "write every cell of the push map here", "write the push map (PNG) here")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_pushes, plant="hybrid")
