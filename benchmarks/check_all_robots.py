"""Run :func:`nvc_pin.check_derivatives` on every robot of the catalogue, fixed and floating base.

``python benchmarks/check_all_robots.py [--seed S] [--states N] [--robots a,b,...] [--no-generated]
[--json FILE] [--quantity-table] [--default-base]`` prints one line per robot and base: nv, nu, whether every
quantity passed, the worst ``err / tol`` and its quantity, and the wall time of the check [s].
``--quantity-table`` adds a Markdown table (the README's): per quantity (its paths merged) and
robot, the largest relative error and the largest ``err / tol``; ``--default-base`` checks only
the base example-robot-data gives each robot. A robot that nvc_pin
refuses to load (a URDF error, a joint that moves no mass) is listed with the reason. The robots:
nvc_pin's own (``cartpole``, ``biped`` with its hybrid rows) and every name of
:data:`nvc_pin.model.catalogue.EXAMPLE_ROBOTS`. Exit status 0 when every check that ran passed.

The first run compiles the generated step of each flat model with ``nv <= 12`` (seconds each,
cached in ``~/.cache/nvc_pin``): time the second run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from nvc_pin import check_derivatives  # noqa: E402
from nvc_pin.exceptions import NvcError  # noqa: E402
from nvc_pin.model.catalogue import EXAMPLE_ROBOTS  # noqa: E402

#: the reports of the checks that ran, by (name, floating base)
REPORTS: dict = {}


def cases(names: list[str], default_base: bool = False) -> list[tuple[str, bool | None]]:
    """``(name, floating_base)`` to check: both bases (or the catalogue's with ``default_base``), the
    biped as it is (planar base)."""
    out: list[tuple[str, bool | None]] = []
    for name in names:
        out += [(name, None)] if name == "biped" or default_base else [(name, False), (name, True)]
    return out


#: the paths inside a quantity's parentheses, merged in the quantity table
PATHS = ("reference", "python", "compiled", "generated", "compiled, generated step")


def family(quantity: str) -> str:
    """The quantity without its path: ``euler F_x (compiled)`` -> ``euler F_x``, ``dJ/dU (euler,
    python)`` -> ``dJ/dU (euler)``."""
    head, _, inside = quantity.partition(" (")
    parts = [p for p in inside.rstrip(")").split(", ") if p and p not in PATHS and p != "generated step"]
    return f"{head} ({', '.join(parts)})" if parts else head


def quantity_table(reports: dict) -> str:
    """Markdown: per quantity family, per robot, ``largest error (worst err/tol)``."""
    cells: dict[str, dict[str, tuple[float, float]]] = {}
    for robot, report in reports.items():
        for r in report.rows:
            e, t = cells.setdefault(family(r.quantity), {}).get(robot, (0.0, 0.0))
            cells[family(r.quantity)][robot] = (max(e, r.largest_error), max(t, r.ratio))
    names = list(reports)
    lines = ["| quantity | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for q, row in cells.items():
        lines.append(
            f"| {q} | " + " | ".join(f"{row[n][0]:.0e} ({row[n][1]:.2f})" if n in row else "-" for n in names) + " |"
        )
    return "\n".join(lines)


def run(name: str, floating: bool | None, args) -> dict:
    """One check: a row of the table (or the reason it was refused)."""
    t0 = time.perf_counter()
    try:
        report = check_derivatives(
            name, floating_base=floating, seed=args.seed, states=args.states, generated=not args.no_generated
        )
    except NvcError as exc:
        return {"robot": name, "floating_base": floating, "refused": str(exc)}
    REPORTS[(name, report.floating_base)] = report
    worst = report.worst
    return {
        "robot": name,
        "floating_base": report.floating_base,
        "nv": report.nv,
        "nu": report.nu,
        "passed": report.passed,
        "quantities": len(report.rows),
        "worst_ratio": worst.ratio,
        "worst_quantity": worst.quantity,
        "worst_where": worst.where,
        "seconds": time.perf_counter() - t0,
        "failures": [f"{r.quantity} at {r.where} (err/tol {r.ratio:.3g})" for r in report.failures()],
    }


def line(r: dict) -> str:
    base = "floating" if r["floating_base"] else "fixed"
    if "refused" in r:
        return f"{r['robot']:27s} {base:8s} refused: {r['refused']}"
    verdict = "pass" if r["passed"] else "FAIL: " + "; ".join(r["failures"])
    return (
        f"{r['robot']:27s} {base:8s} {r['nv']:4d} {r['nu']:4d} {r['worst_ratio']:9.3f}  {r['seconds']:6.1f}  "
        f"{r['worst_quantity']:42s} {verdict}"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--states", type=int, default=3)
    p.add_argument("--robots", default=None, help="comma-separated names (default: all)")
    p.add_argument("--no-generated", action="store_true")
    p.add_argument("--json", default=None)
    p.add_argument("--quantity-table", action="store_true", help="also print the per-quantity Markdown table")
    p.add_argument("--default-base", action="store_true", help="only the catalogue's base of each robot")
    args = p.parse_args(argv)
    names = args.robots.split(",") if args.robots else ["cartpole", "biped", *EXAMPLE_ROBOTS]
    print(
        f"{'robot':27s} {'base':8s} {'nv':>4s} {'nu':>4s} {'worst e/t':>9s}  {'time s':>6s}  "
        f"{'worst quantity':42s} result"
    )
    rows = []
    for name, floating in cases(names, args.default_base):
        rows.append(run(name, floating, args))
        print(line(rows[-1]), flush=True)
    ran = [r for r in rows if "refused" not in r]
    bad = [r for r in ran if not r["passed"]]
    worst = max(ran, key=lambda r: r["worst_ratio"], default=None)
    print(
        f"{len(ran)} checks ran, {len(bad)} failed, {len(rows) - len(ran)} refused; worst err/tol "
        f"{worst['worst_ratio']:.3f} ({worst['robot']}, {worst['worst_quantity']}); "
        f"{sum(r['seconds'] for r in ran):.0f} s in all"
        if worst
        else "no check ran"
    )
    if args.quantity_table:
        print(
            quantity_table({f"{n}{' (free flyer)' if f and n != 'biped' else ''}": r for (n, f), r in REPORTS.items()})
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"seed": args.seed, "states": args.states, "rows": rows}, fh, indent=2)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
