"""``nvc-pin montecarlo``, ``nvc-pin sweep`` and ``nvc-pin figure``: the cart-pole experiments.

``nvc-pin montecarlo cartpole --trials 50 --controller nvc --seed S --jobs J --json F --plot F``
``nvc-pin sweep cartpole-q --grid 7 --controllers nvc,ilqr --jobs J --json F --plot F``
``nvc-pin sweep-merge A.json B.json --json F --plot F``
``nvc-pin figure fig3|fig4a --json F --plot F``

Each takes ``--paper`` and the plant options of :mod:`nvc_pin.cli.plant` (default plant: RK4 with
5 substeps per period); every JSON records the plant under ``"plant"``.
"""

from __future__ import annotations

import argparse
import json

from ..exceptions import InvalidParameter
from .arguments import add_file_options, count, positive_float, positive_floats
from .plant import add_paper_option, add_plant_options, cartpole_params, plant_spec


def _controllers(text: str) -> list[str]:
    from ..control.registry import controller_names

    names = [s.strip() for s in text.split(",") if s.strip()]
    for n in names:
        if n not in controller_names():
            raise InvalidParameter("controller", n, f"one of {', '.join(controller_names())}")
    if not names:
        raise InvalidParameter("controller", text, f"a comma-separated list of {', '.join(controller_names())}")
    return names


def _parallel_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=count(1), default=1, help="parallel workers (default 1)")
    p.add_argument("--backend", choices=("joblib", "dask"), default="joblib")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")


def _files(p: argparse.ArgumentParser) -> None:
    add_paper_option(p)
    add_plant_options(p)
    from ..systems.cartpole import CartPoleParams

    memory = [name for name, on in (("the default", CartPoleParams().nvc.step_memory),
                                    ("--paper", CartPoleParams.paper().nvc.step_memory)) if on]
    p.add_argument("--no-step-memory", action="store_true",
                   help="NVC runs Algorithm I verbatim (every line search starts at beta = 0; the step memory is on "
                        f"with {' and '.join(memory) or 'neither setting'})")
    p.add_argument("--no-generated", action="store_true",
                   help="Pinocchio's compiled algorithms instead of the cart-pole's generated step")
    add_file_options(p, "write the results here")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def _params(args):
    p = cartpole_params(args)
    if getattr(args, "u_max", None) is not None:
        p.u_max = float(args.u_max)
    if getattr(args, "no_step_memory", False):
        p.nvc = p.nvc.replace(step_memory=False)
    if getattr(args, "no_generated", False):
        p.generated = False
    return p


def _montecarlo(args) -> int:
    from ..experiments.cartpole.montecarlo import montecarlo

    data = montecarlo(_controllers(args.controller), trials=args.trials, seed=args.seed, duration=args.duration,
                      jobs=args.jobs, backend=args.backend, scheduler=args.scheduler, json_path=args.json,
                      plot_path=args.plot, params=_params(args), progress=not args.quiet,
                      overrides=_overrides(args.set), plant=plant_spec(args))
    if not args.quiet:
        print(json.dumps(data["summary"], indent=2))
    return 0


def _overrides(pairs) -> dict:
    """``["gamma=1.0", "nominal=plan"]`` -> ``{"gamma": 1.0, "nominal": "plan"}`` (numbers parsed)."""
    out = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise InvalidParameter("--set", pair, "KEY=VALUE, e.g. gamma=1.0")
        text = value.strip()
        if text.lower() in ("true", "false"):
            out[key.strip()] = text.lower() == "true"
            continue
        try:
            out[key.strip()] = int(text) if text.lstrip("-").isdigit() else float(text)
        except ValueError:
            out[key.strip()] = text
    return out


def _sweep(args) -> int:
    from ..experiments.cartpole.sweep import sweep_q

    data = sweep_q(_controllers(args.controllers), grid=args.grid, decades=args.decades, duration=args.duration,
                   jobs=args.jobs, backend=args.backend, scheduler=args.scheduler, json_path=args.json,
                   plot_path=args.plot, params=_params(args), progress=not args.quiet, plant=plant_spec(args))
    if not args.quiet:
        print(json.dumps(data["summary"], indent=2))
    return 0


def _sweep_merge(args) -> int:
    from ..experiments.cartpole.sweep import merge_sweeps, plot_sweep
    from ..experiments.common import write_json

    datas = []
    for path in args.inputs:
        try:
            with open(path, encoding="utf-8") as fh:
                datas.append(json.load(fh))
        except json.JSONDecodeError as exc:
            raise InvalidParameter("sweep JSON", path, f"a JSON file written by 'nvc-pin sweep' ({exc})") from None
    data = merge_sweeps(datas)
    write_json(args.json, data)
    if args.plot:
        plot_sweep(data, args.plot)
    if not args.quiet:
        print(json.dumps(data["summary"], indent=2))
    return 0


def _figure(args) -> int:
    from ..experiments.cartpole import figures

    kw = dict(json_path=args.json, plot_path=args.plot, progress=not args.quiet, jobs=args.jobs, params=_params(args),
              plant=plant_spec(args))
    if args.duration is not None:
        kw["duration"] = args.duration
    if args.name == "fig3":
        if args.limits:
            kw["limits"] = args.limits
        if args.limit_duration is not None:
            kw["limit_duration"] = args.limit_duration
        data = figures.fig3(**kw)
    else:
        data = figures.fig4a(**kw)
    if not args.quiet:
        print(json.dumps(data["summary"], indent=2))
    return 0


def register(subparsers, run_subparsers=None) -> None:
    """Add ``montecarlo``, ``sweep`` and ``figure`` to the top-level ``nvc-pin`` parser."""
    from ..systems.cartpole import CartPoleParams

    mc = subparsers.add_parser("montecarlo", help="Monte Carlo over initial angles (Fig. 4b)")
    mc.add_argument("system", choices=("cartpole",))
    mc.add_argument("--trials", type=count(1), default=50, help="trials per controller (default 50)")
    mc.add_argument("--controller", default="nvc", help="a name or a comma-separated list (nvc,sac,...)")
    mc.add_argument("--seed", type=count(0), default=0, help="trial i draws its angle from [seed, i] (default 0)")
    mc.add_argument("--duration", type=positive_float, default=15.0, help="simulated time per trial [s] (default 15)")
    mc.add_argument("--u-max", type=positive_float, default=None,
                    help=f"force limit [N] (default {CartPoleParams.u_max:g})")
    mc.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="controller argument beyond Table II, repeatable (e.g. --set gamma=1.0)")
    _parallel_options(mc)
    _files(mc)
    mc.set_defaults(func=_montecarlo)

    sw = subparsers.add_parser("sweep", help="sweep over the theta and x_c weights of Q (Fig. 5)")
    sw.add_argument("system", choices=("cartpole-q",))
    sw.add_argument("--grid", type=count(2), default=7, help="points per axis (default 7)")
    sw.add_argument("--decades", type=positive_float, default=2.0,
                    help="decades each way of Table II's weight (default 2)")
    sw.add_argument("--controllers", default="nvc,ilqr")
    sw.add_argument("--duration", type=positive_float, default=15.0, help="simulated time per cell [s] (default 15)")
    sw.add_argument("--u-max", type=positive_float, default=None,
                    help=f"force limit [N] (default {CartPoleParams.u_max:g})")
    _parallel_options(sw)
    _files(sw)
    sw.set_defaults(func=_sweep)

    sm = subparsers.add_parser("sweep-merge", help="merge sweeps of separately run controllers into one figure")
    sm.add_argument("inputs", nargs="+", metavar="SWEEP.json", help="JSON files written by 'nvc-pin sweep'")
    add_file_options(sm, "write the merged sweep here")
    sm.add_argument("--quiet", action="store_true", help="no summary")
    sm.set_defaults(func=_sweep_merge)

    fg = subparsers.add_parser("figure", help="the paper's cart-pole figures (fig3, fig4a)")
    fg.add_argument("name", choices=("fig3", "fig4a"))
    fg.add_argument("--duration", type=positive_float, default=None, help="simulated time [s] (default 15)")
    fg.add_argument("--limits", type=positive_floats, default=None,
                    help="fig3: comma-separated force limits to search [N]")
    fg.add_argument("--limit-duration", type=positive_float, default=None, help="fig3: time given to each limit [s]")
    fg.add_argument("--jobs", type=count(1), default=1, help="parallel workers (default 1)")
    _files(fg)
    fg.set_defaults(func=_figure)
