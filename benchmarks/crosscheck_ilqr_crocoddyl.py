#!/usr/bin/env python3
"""Cross-check of nvc_pin's box iLQR against Crocoddyl's BoxFDDP on one open-loop swing-up.

The problem is Table II's cart-pole (``urdf/cartpole.urdf``): state ``x = (x_c, cos th, sin th,
xdot_c, thdot)``, ``J = sum_{k<N} dt 1/2 e_k^T Q e_k`` with ``Q = diag(2e4, 3e4, 0, 0)`` on the
tangent error ``(x_c, th, xdot_c, thdot)`` to the upright goal, no control or terminal cost,
``T = 2.2 s``, ``dt = 5 ms`` (``N = 440``), semi-implicit Euler, ``|u| <= 20 N`` on the cart, from
``x0`` = hanging down at rest, both solvers started from ``U = 0``.

Two processes, because the crocoddyl 3.2.1 wheel needs pin 4.0.0 and nvc_pin runs on pin 4.1
(see ``benchmarks/crocoddyl_env.sh``):

* this script, in nvc_pin's environment: our iLQR (``mode="unlimited"`` to convergence), then
  the Crocoddyl half as a subprocess in ``--croc-python`` (default ``/work/venv-croc/bin/python``)
  with ``--croc-part``, which builds the problem with ``benchmarks/peers/crocoddyl_cartpole.build_problem``
  (full actuation, hinge torque boxed to ``[0, 0]``) and never imports nvc_pin;
* each solution is then evaluated by the other side's cost (``J_ours(U_croc)`` with nvc_pin,
  ``J_croc(U_ours)`` with Crocoddyl), and each solver is warm-started from the other's solution,
  which tells a disagreement of the models from two local minima.

"To convergence" for our iLQR: :meth:`ILQR.iterate` until the relative decrease of an accepted
step is below ``--tol`` or the regularisation reaches ``mu_max`` without a decrease (a failed
line search raises ``mu`` and tries again; :meth:`ILQR.improve` would stop at the first one).

Usage: ``python benchmarks/crosscheck_ilqr_crocoddyl.py [--json out.json]`` (from the repo root).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


# ----------------------------------------------------------------- Crocoddyl half (pin 4.0.0 venv)
def croc_part(inp: str, out: str) -> None:
    """Solve with BoxFDDP from each initial guess in ``inp``; evaluate given plans; write ``out``."""
    import crocoddyl
    import pinocchio as pin

    sys.path.insert(0, str(HERE / "peers"))
    import crocoddyl_cartpole as peer

    cfg = json.load(open(inp))
    model = peer.load_model(Path(cfg["urdf"]))
    x0 = np.array(cfg["x0"])
    problem, running = peer.build_problem(model, cfg["u_max"], x0, nthreads=1)
    res = {"versions": {"crocoddyl": crocoddyl.__version__, "pinocchio": pin.__version__}, "solves": {},
           "costs": {}, "model_check": peer.check_model(model, 200)}

    def us_of(U):  # cart force -> full actuation (hinge torque 0)
        return [np.array([float(u[0]), 0.0]) for u in U]

    for name, U in cfg["evaluate"].items():  # Crocoddyl's cost of a given plan (a rollout)
        us = us_of(U)
        xs = problem.rollout(us)
        res["costs"][name] = float(problem.calc(xs, us))
    for name, U in cfg["starts"].items():
        solver = crocoddyl.SolverBoxFDDP(problem)
        solver.th_stop = cfg["th_stop"]
        us = us_of(U)
        xs = problem.rollout(us)
        t0 = time.perf_counter()
        ok = solver.solve(xs, us, cfg["maxiter"], True, 1e-9)
        sec = time.perf_counter() - t0
        res["solves"][name] = {"converged": bool(ok), "iterations": int(solver.iter), "cost": float(solver.cost),
                               "U": [[float(u[0])] for u in solver.us], "hinge_max": float(max(abs(u[1]) for u in solver.us)),
                               "seconds": sec, "stop": float(solver.stop)}
    json.dump(res, open(out, "w"))


# -------------------------------------------------------------------------- our half (pin 4.1)
def solve_ours(ilqr, x0, U, tol: float, max_iterations: int):
    """Our iLQR iterations from ``U`` until the relative decrease < ``tol`` or ``mu`` saturates."""
    J = ilqr.problem.cost(x0, U)
    accepted = failures = 0
    t0 = time.perf_counter()
    for _ in range(max_iterations):
        Un, Jn, ok, _, _ = ilqr.iterate(x0, U, J)
        if not ok:
            failures += 1
            if ilqr.mu >= ilqr.mu_max:
                break
            continue
        accepted += 1
        rel = (J - Jn) / max(abs(J), 1e-300)
        U, J = Un, Jn
        if rel < tol:
            break
    return U, J, accepted, failures, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--croc-part", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--croc-python", default=os.environ.get("VENV_CROC", "/work/venv-croc") + "/bin/python")
    ap.add_argument("--u-max", type=float, default=20.0, help="cart force limit [N]")
    ap.add_argument("--tol", type=float, default=1e-10, help="our stop: relative decrease of J per iteration")
    ap.add_argument("--max-iterations", type=int, default=2000)
    ap.add_argument("--th-stop", type=float, default=1e-12, help="Crocoddyl's stopping threshold")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    if args.croc_part:
        croc_part(*args.croc_part)
        return 0

    from nvc_pin.control.baselines.ilqr import ILQR
    from nvc_pin.model.catalogue import project_urdf
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state

    params = CartPoleParams(u_max=args.u_max)
    problem = cartpole_problem(params)
    x0 = initial_state(problem.robot, np.pi)
    U0 = np.zeros((problem.N, 1))

    def new_ilqr():
        return ILQR(problem, mode="unlimited", u_min=-args.u_max, u_max=args.u_max)

    ilqr = new_ilqr()
    U_ours, J_ours, acc, fail, sec = solve_ours(ilqr, x0, U0, args.tol, args.max_iterations)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = {"urdf": project_urdf("cartpole"), "x0": x0.tolist(), "u_max": args.u_max, "th_stop": args.th_stop,
               "maxiter": args.max_iterations, "starts": {"zeros": U0.tolist(), "ours": U_ours.tolist()},
               "evaluate": {"ours": U_ours.tolist(), "zeros": U0.tolist()}}
        inp, out = os.path.join(tmp, "in.json"), os.path.join(tmp, "out.json")
        json.dump(cfg, open(inp, "w"))
        proc = subprocess.run([args.croc_python, __file__, "--croc-part", inp, out], capture_output=True, text=True)
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            raise SystemExit(f"the Crocoddyl half failed in {args.croc_python}")
        croc = json.load(open(out))
    cz = croc["solves"]["zeros"]
    U_croc = np.array(cz["U"])
    # our iLQR warm-started from Crocoddyl's solution
    U_w, J_w, acc_w, fail_w, _ = solve_ours(new_ilqr(), x0, U_croc, args.tol, args.max_iterations)
    cw = croc["solves"]["ours"]
    rows = [
        ("ours (iLQR unlimited) from U=0", acc, fail, J_ours, problem.cost(x0, U_ours), croc["costs"]["ours"], sec),
        ("Crocoddyl BoxFDDP from U=0", cz["iterations"], None, cz["cost"], problem.cost(x0, U_croc), cz["cost"],
         cz["seconds"]),
        ("ours from Crocoddyl's U", acc_w, fail_w, J_w, J_w, None, None),
        ("Crocoddyl from our U", cw["iterations"], None, cw["cost"], problem.cost(x0, np.array(cw["U"])), cw["cost"],
         cw["seconds"]),
    ]
    print(f"cart-pole swing-up, N = {problem.N}, dt = {problem.dt} s, |u| <= {args.u_max} N, x0 = hanging, U0 = 0; "
          f"Crocoddyl {croc['versions']['crocoddyl']} / pin {croc['versions']['pinocchio']} (model check "
          f"{croc['model_check']['max_abs_acc_err_vs_aba']:.1e}); J(U=0): ours {problem.cost(x0, U0):.10g}, "
          f"Crocoddyl {croc['costs']['zeros']:.10g}")
    print(f"{'run':34s} {'iters':>6s} {'failed':>6s} {'J (own)':>16s} {'J_ours(U)':>16s} {'J_croc(U)':>16s} {'s':>7s}")
    for name, it, fl, J, Jo, Jc, s in rows:
        print(f"{name:34s} {it:6d} {'' if fl is None else fl:>6} {J:16.10g} {Jo:16.10g} "
              f"{'' if Jc is None else f'{Jc:16.10g}':>16s} {'' if s is None else f'{s:7.3f}':>7s}")
    d = np.abs(U_ours - U_croc)
    print(f"max |U_ours - U_croc| = {d.max():.4g} N (at k = {int(d.argmax())}), mean {d.mean():.4g} N; "
          f"after cross warm starts: |U_ours<-croc - U_croc| = {np.abs(U_w - U_croc).max():.4g} N, "
          f"|U_croc<-ours - U_ours| = {np.abs(np.array(cw['U']) - U_ours).max():.4g} N; "
          f"Crocoddyl hinge |tau| max {cz['hinge_max']:.1e}")
    big = np.flatnonzero(d[:, 0] > 1.0)
    bound = lambda U: int(np.sum(np.abs(U) >= args.u_max - 1e-6))  # noqa: E731
    print(f"steps with |dU| > 1 N: {big.size} of {problem.N}, first at k = {int(big[0]) if big.size else -1} "
          f"(t = {big[0] * problem.dt if big.size else float('nan'):.3f} s); controls at a bound: ours {bound(U_ours)}, "
          f"Crocoddyl {bound(U_croc)}; relative cost difference {abs(J_ours - cz['cost']) / J_ours:.2e}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": [dict(zip(("run", "iterations", "failed", "J_own", "J_ours", "J_croc", "seconds"), r,
                                         strict=True)) for r in rows],
                       "max_abs_dU": float(d.max()), "steps_dU_over_1N": int(big.size),
                       "first_step_dU_over_1N": int(big[0]) if big.size else None, "U_ours": U_ours[:, 0].tolist(), "U_croc": U_croc[:, 0].tolist(),
                       "croc": {k: v for k, v in croc.items() if k != "solves"}}, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
