"""The ``nvc-pin`` command line.

``nvc-pin run cartpole [--u-max F] [--theta0 RAD] [--duration S] [--paper] [--plant KIND] [--noise SIGMAS]
[--delay STEPS] [--json FILE] ...`` runs the cart-pole inversion on a plant that is not the
controller's model (RK4, 5 substeps per period, unless ``--plant`` says otherwise; the options
are :mod:`nvc_pin.cli.plant`'s) and prints a one-screen summary. Other
subcommands are registered by the modules that own them (``register(subparsers)``). User
errors (:class:`~nvc_pin.exceptions.NvcError`) print one line and exit with status 2, and so do
usage errors, found before anything runs: numbers out of range (:mod:`nvc_pin.cli.arguments`) and
output files (``--json``, ``--plot``, ``--html`` of any command) that cannot be written
(:func:`check_output_files`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys

from ..exceptions import NvcError
from .arguments import OUTPUT_OPTIONS, finite_float, output_file, positive_float

#: modules that add subcommands through ``register(subparsers)``; absent ones are skipped
SUBCOMMAND_MODULES = ("nvc_pin.cli.biped", "nvc_pin.cli.experiments", "nvc_pin.cli.urdf", "nvc_pin.cli.bench",
                      "nvc_pin.cli.check", "nvc_pin.cli.legged")


#: kept for the modules that import them from here (:mod:`nvc_pin.cli.arguments` defines them)
_finite_float, _positive_float = finite_float, positive_float


def add_output_options(p: argparse.ArgumentParser) -> None:
    """``--json``, ``--plot``, ``--html``, ``--meshcat``, ``--quiet`` shared by runs."""
    p.add_argument("--json", metavar="FILE", help="write the JSON summary here")
    p.add_argument("--plot", metavar="FILE", help="write a PNG of states, controls, cost and compute time")
    p.add_argument("--html", metavar="FILE", help="write a self-contained Meshcat recording (plays offline)")
    p.add_argument("--meshcat", action="store_true", help="play the run in a live Meshcat viewer (127.0.0.1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary (for scripts)")


def write_outputs(args, result, summary: dict, markers=None, to_display_q=None, robot=None, plot=None) -> None:
    """Write the files asked for by :func:`add_output_options` for a run with ``times`` and
    ``states``; ``robot`` defaults to ``result.robot``, ``plot(result, path)`` to
    :func:`nvc_pin.viz.plots.plot_run`. The JSON records its provenance (:func:`nvc_pin.experiments.provenance.stamp`)."""
    if args.json:
        from ..experiments.provenance import stamp

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(stamp(dict(summary)), fh, indent=2, default=float)
    if args.plot:
        if plot is None:
            from ..viz.plots import plot_run as plot
        plot(result, args.plot)
    if args.html or args.meshcat:
        from .. import viz

        robot = result.robot if robot is None else robot
        if args.html:
            viz.record_html(robot, result.times, result.states, args.html, markers=markers,
                            to_display_q=to_display_q)
        if args.meshcat:
            viz.play_live(robot, result.times, result.states, loop=False, markers=markers,
                          to_display_q=to_display_q)


def _run_cartpole(args) -> int:
    from ..sim.closed_loop import simulate
    from ..systems.cartpole import cartpole_nvc, initial_state, inversion_outcome, paper_state
    from .plant import cartpole_params, plant_spec

    params = cartpole_params(args, u_max=args.u_max, theta0=args.theta0, duration=args.duration)
    changes = {name: value for name, value in (("gamma", args.gamma), ("saturation", args.saturation))
               if value is not None}
    if args.no_step_memory:
        changes["step_memory"] = False
    params.nvc = params.nvc.replace(**changes)
    if args.no_generated:
        params.generated = False
    ctl = cartpole_nvc(params)
    robot = ctl.problem.robot
    x0 = initial_state(robot, params.theta0)
    spec = plant_spec(args)
    fallbacks = []
    result = simulate(ctl, x0, params.duration, plant=spec.build(robot, ctl.dt), progress=not args.quiet,
                      callback=lambda i, t, x, u: fallbacks.append(ctl.last_info.qp_fallback is not None),
                      **spec.sim_options())
    outcome = inversion_outcome(result)
    summary = result.summary()
    summary["plant"] = {"kind": spec.kind, **summary["plant"]}
    if params.nvc.saturation == "qp":
        summary["qp_fallback_steps"] = int(sum(fallbacks))
    summary.update(outcome)
    summary["final_state_paper"] = dict(zip(("x_c", "xdot_c", "theta", "thetadot"),
                                            paper_state(result.states[-1])[0].tolist()))
    summary["params"] = params.as_dict()
    summary["paper_setting"] = bool(args.paper)
    summary["saturation"] = params.nvc.saturation
    summary["generated_step"] = ctl.problem.discretization.uses_generated
    markers = None
    if args.html or args.meshcat:
        from ..viz import Markers

        markers = Markers(goal_q=ctl.problem.cost_model.x_goal[: robot.nq])
    write_outputs(args, result, summary, markers=markers)
    if not args.quiet:
        print(format_cartpole_summary(summary))
    return 0 if outcome["success"] else 1


def format_cartpole_summary(s: dict) -> str:
    """The one-screen summary of a cart-pole run."""
    from ..sim.plants.record import format_plant

    fs = s["final_state_paper"]
    ms = s["compute_ms_per_step"]
    p = s["params"]
    nvc = p.get("nvc", p)  # NVC's settings are nested under "nvc" (flat in older files)
    conv = "never" if s["converged_at"] is None else f"{s['converged_at']:.2f} s"
    lines = [
        f"nvc-pin: cart-pole inversion by NVC ({s['saturation']} saturation)",
        f"  limits |u| <= {p['u_max']:g} N, theta0 = {p['theta0']:.4g} rad, T = {p['horizon']} s, "
        f"ts = {p['ts']} s, gamma = {nvc['gamma']}, R = {nvc['R']}",
        f"  plant         : {format_plant(s['plant'])}",
        f"  result        : {'INVERTED' if s['success'] else 'NOT inverted'} ({s['status']})",
        f"  converged at  : {conv}",
        f"  final state   : x_c = {fs['x_c']:+.4f} m, theta = {fs['theta']:+.4f} rad, "
        f"xdot_c = {fs['xdot_c']:+.4f} m/s, thetadot = {fs['thetadot']:+.4f} rad/s",
        f"  max |u|       : {max(s['max_abs_u']):.3f} N",
        f"  compute/step  : median {ms['median']:.2f} ms, p90 {ms['p90']:.2f} ms, max {ms['max']:.2f} ms"
        + (" (generated step)" if s.get("generated_step") else " (Pinocchio's algorithms)"),
        f"  realtime x    : {s['realtime_factor']:.2f} (ts / compute)",
    ]
    return "\n".join(lines)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump): ``nvc-pin: error: ...``, exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        _usage_error(self.prog, message)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    from ..control.nvc_settings import SATURATION_CHOICES
    from ..systems.cartpole import CartPoleParams
    from .plant import add_paper_option, add_plant_options

    robust, paper = CartPoleParams().nvc, CartPoleParams.paper().nvc
    parser = _Parser(prog="nvc-pin", description="Needle Variation Controller on Pinocchio robots")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a controller on a robot in closed loop")
    run_sub = run.add_subparsers(dest="system", required=True)
    cp = run_sub.add_parser("cartpole", help="cart-pole inversion (Table II)")
    cp.add_argument("--u-max", type=positive_float, default=CartPoleParams.u_max,
                    help=f"force limit [N] (default {CartPoleParams.u_max:g})")
    cp.add_argument("--theta0", type=finite_float, default=math.pi, help="initial angle [rad] (default pi)")
    cp.add_argument("--duration", type=positive_float, default=CartPoleParams.duration,
                    help=f"simulated time [s] (default {CartPoleParams.duration:g})")
    cp.add_argument("--gamma", type=positive_float, default=None,
                    help=f"alpha_d = -gamma J (default {robust.gamma}; {paper.gamma} with --paper)")
    cp.add_argument("--saturation", choices=SATURATION_CHOICES, default=None,
                    help=f"how v + w meets the limits (default {robust.saturation}; {paper.saturation} with --paper)")
    cp.add_argument("--no-step-memory", action="store_true",
                    help="Algorithm I verbatim: every line search starts at beta = 0 (the default "
                         f"{'has' if robust.step_memory else 'has no'} step memory; --paper "
                         f"{'has it' if paper.step_memory else 'has none'})")
    cp.add_argument("--no-generated", action="store_true",
                    help="Pinocchio's compiled algorithms instead of the cart-pole's generated step (the same "
                         "numbers to rounding; a closed loop follows its rounding)")
    add_paper_option(cp)
    add_plant_options(cp)
    add_output_options(cp)
    cp.set_defaults(func=_run_cartpole)
    for name in SUBCOMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        mod.register(sub, run_sub)
    return parser


def check_output_files(args: argparse.Namespace) -> None:
    """Every output file of :data:`~nvc_pin.cli.arguments.OUTPUT_OPTIONS` that ``args`` names can be
    written (:func:`~nvc_pin.cli.arguments.output_file`), and no two name one file: else a usage
    error (one line, exit status 2) before the command runs."""
    prog = " ".join(["nvc-pin"] + [str(getattr(args, k)) for k in ("command", "system") if getattr(args, k, None)])
    seen: dict[str, str] = {}
    for name in OUTPUT_OPTIONS:
        path = getattr(args, name, None)
        if path is None:
            continue
        try:
            output_file(path)
        except argparse.ArgumentTypeError as exc:
            _usage_error(prog, f"argument --{name}: {exc}")
        key = os.path.realpath(path)
        if key in seen:
            _usage_error(prog, f"--{seen[key]} and --{name} name the same file {path!r}; expected a file for each")
        seen[key] = name


def _usage_error(prog: str, message: str):
    """Print ``nvc-pin: error: MESSAGE (see PROG --help)`` and exit with status 2."""
    print(f"nvc-pin: error: {message} (see {prog} --help)", file=sys.stderr)
    raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``nvc-pin``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        check_output_files(args)
    except SystemExit as exc:  # --help (0) or a usage error (2), already printed
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except NvcError as exc:
        print(f"nvc-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("nvc-pin: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"nvc-pin: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
