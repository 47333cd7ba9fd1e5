"""``nvc-pin check-derivatives URDF_OR_NAME``: every derivative nvc_pin computes for a robot, against
central finite differences on the manifold (:func:`nvc_pin.checks.check_derivatives`).

``nvc-pin check-derivatives URDF_OR_NAME [--floating-base | --fixed-base] [--seed S] [--states N]
[--horizon N] [--no-generated] [--only GROUPS] [--json FILE]`` prints one row per quantity (the worst entry, its
relative error, its tolerance and their ratio) and exits 0 when every row passes, 1 when one
fails (the last line names the failing entries). ``biped`` adds the hybrid rows (steps and
gradients through a touchdown, forward and backward); a quadruped (``solo12``, ``go1``, ``anymal``, ...)
adds the legged rows (contact dynamics, touchdown impulse, the scheduled step and a trot's gradients
through a touchdown).
"""

from __future__ import annotations

import json


def _run(args) -> int:
    from ..checks import check_derivatives

    floating = True if args.floating_base else (False if args.fixed_base else None)
    only = [g.strip() for g in args.only.split(",") if g.strip()] if args.only else None
    report = check_derivatives(
        args.robot,
        floating_base=floating,
        seed=args.seed,
        states=args.states,
        horizon=args.horizon,
        generated=not args.no_generated,
        only=only,
    )
    print(report.format())
    if args.json:
        from ..experiments.provenance import stamp

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(stamp(json.loads(report.to_json())), fh, indent=2)
    return 0 if report.passed else 1


def register(sub, run_sub) -> None:
    """Add ``check-derivatives``."""
    from .arguments import count

    p = sub.add_parser(
        "check-derivatives",
        help="check every derivative (ABA, F_x, F_u, dJ/dU, costates, ...) of a robot against "
        "central finite differences",
    )
    p.add_argument("robot", help="a URDF path, cartpole, biped, or an example-robot-data name (ur5, solo12, ...)")
    base = p.add_mutually_exclusive_group()
    base.add_argument("--floating-base", action="store_true", help="add a free-flyer base")
    base.add_argument(
        "--fixed-base",
        action="store_true",
        help="no free flyer, also for the robots example-robot-data gives one (solo12, talos, ...)",
    )
    p.add_argument(
        "--seed", type=count(0), default=0, help="seed of the random states, controls and weights (default 0)"
    )
    p.add_argument("--states", type=count(1), default=3, help="random states per quantity (default 3)")
    p.add_argument("--horizon", type=count(1), default=4, help="steps of the gradient checks (default 4)")
    p.add_argument("--no-generated", action="store_true", help="do not check (nor compile) the generated step")
    p.add_argument(
        "--only",
        default=None,
        metavar="GROUPS",
        help="comma-separated groups: aba, steps, gradients, feedback, hybrid; the quadrupeds' contact, impulse, "
        "legged-step, legged-gradient, legged-feedback (default: all)",
    )
    p.add_argument("--json", metavar="FILE", help="write the report (every row) here")
    p.set_defaults(func=_run)
