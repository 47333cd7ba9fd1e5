"""``nvc-pin bench cartpole|scaling``: the performance tables (:mod:`nvc_pin.experiments.bench.cartpole`,
:mod:`nvc_pin.experiments.bench.scaling`).

``nvc-pin bench cartpole [--duration 6] [--rounds 3] [--controllers LIST] [--crocoddyl-python PATH]
[--crocoddyl-paper] [--plant rk4 ...] [--json F]``: the robust NVC, NVC on Table II, our iLQR and
Crocoddyl's BoxFDDP per control update, in closed loop on a plant that is not the model
``nvc-pin bench scaling [--repeats 20] [--no-python-path] [--json F]``: NVC and our iLQR per iteration
"""

from __future__ import annotations

import argparse
import json

from ..exceptions import InvalidParameter, PeerNotFound
from .arguments import add_file_options, count, positive_float
from .plant import add_plant_options, plant_spec


def _crocoddyl_interpreter(args) -> tuple[str | None, str | None]:
    """``(interpreter, None)`` of the Crocoddyl peer, or ``(None, why it does not run)``.

    The peer is tooling of the source repository (:mod:`nvc_pin.experiments.bench.peer`): without it
    (an installed wheel) the row is skipped with the reason, unless ``--crocoddyl-python`` asked for it.

    Raises:
        PeerNotFound: ``--crocoddyl-python`` was given and the peer's runner is not there.
    """
    from ..experiments.bench.peer import peer_runner

    if args.no_crocoddyl:
        return None, None
    try:
        runner = peer_runner()
    except PeerNotFound as exc:
        if args.crocoddyl_python:
            raise
        return None, str(exc)
    croc = runner.crocoddyl_python(args.crocoddyl_python)
    if croc is None:
        return None, (f"pass --crocoddyl-python PATH or set ${runner.CROCODDYL_PYTHON_ENV} to an interpreter with "
                      "crocoddyl; benchmarks/crocoddyl_env.sh makes one")
    return croc, None


def _run(args) -> int:
    from ..experiments.bench import cartpole as bench
    from ..experiments.bench import scaling

    if args.what == "cartpole":
        names = [s.strip() for s in args.controllers.split(",") if s.strip()]
        valid = [b + s for b in bench.CARTPOLE_BASES for s in ("", "@pinocchio")]
        for n in names:
            if n not in valid:
                raise InvalidParameter("controllers", n, "a comma-separated list of " + ", ".join(valid)
                                       + " (@pinocchio: Pinocchio's compiled algorithms, not the generated step)")
        spec = plant_spec(args)
        croc, skipped = _crocoddyl_interpreter(args)
        cases = ("crocoddyl", "crocoddyl-paper") if args.crocoddyl_paper else ("crocoddyl",)
        res = bench.bench_cartpole(args.duration, args.rounds, controllers=names, croc_python=croc,
                                   progress=not args.quiet, plant=spec, crocoddyl_cases=cases)
        if skipped and not args.quiet:
            print(f"(Crocoddyl not run: {skipped})")
        text = bench.format_cartpole(res)
    else:
        res = scaling.bench_scaling(args.repeats, python_path=not args.no_python_path, progress=not args.quiet)
        text = scaling.format_scaling(res)
    print(text)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)
    return 0


def register(sub, run_sub) -> None:
    """Add ``bench``."""
    p = sub.add_parser("bench", help="performance tables: cart-pole against iLQR and Crocoddyl, scaling",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=("cartpole", "scaling"))
    p.add_argument("--duration", type=positive_float, default=6.0, help="cartpole: closed-loop length per round [s]")
    p.add_argument("--rounds", type=count(1), default=3, help="cartpole: alternating rounds")
    p.add_argument("--controllers", default="nvc,nvc-paper,ilqr,nvc@pinocchio,ilqr@pinocchio",
                   help="cartpole: ours to time (nvc: the robust default; nvc-paper: Table II's setting; ilqr: our "
                        "box-iLQR on nvc's problem; name@pinocchio: on Pinocchio's compiled algorithms instead of "
                        "the generated step)")
    p.add_argument("--crocoddyl-python", metavar="PATH", help="cartpole: an interpreter that has crocoddyl")
    p.add_argument("--crocoddyl-paper", action="store_true",
                   help="cartpole: also run Crocoddyl on Table II's problem (T = 2.2 s, Q only)")
    p.add_argument("--no-crocoddyl", action="store_true", help="cartpole: skip the Crocoddyl peer")
    p.add_argument("--repeats", type=count(1), default=20, help="scaling: repeats per measurement")
    p.add_argument("--no-python-path", action="store_true", help="scaling: skip the NVC_PIN_NATIVE=0 column")
    add_file_options(p, "write the results here", plot_help=None)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_plant_options(p)
    p.set_defaults(func=_run)
