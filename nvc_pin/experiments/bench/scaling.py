"""``nvc-pin bench scaling``: time per NVC iteration against the horizon N and against model size nv.

Each row is beside the bare-Pinocchio floor of the same horizon
(:func:`~nvc_pin.experiments.bench.timing.python_floor_ms`) and our box-constrained iLQR's time
per iteration on the same problem (:mod:`nvc_pin.experiments.bench.iterations`: derivative sweep
+ Riccati backward pass with box QP + forward pass(es)), timed in alternation, with the ratio
NVC/iLQR that the paper claims to be at most 1/2 (:data:`CLAIMED_NVC_ILQR`).

Both controllers run on the model's generated step where it can be made
(:mod:`nvc_pin.backends.generated`; NVC's costates by vector-Jacobian products). Times are
wall-clock [ms]; these machines are noisy, so quote ratios from one run.
"""

from __future__ import annotations

import sys

import numpy as np

from ...exceptions import SolverError
from .iterations import ITERATIONS, ilqr_update, nvc_iteration_ms, nvc_update, scaling_problem
from .timing import alternating_medians_ms, machine_line, median_ms, python_floor_ms

#: step of the model-size table [s]
MODEL_DT = 0.005
SCALING_ROBOTS = ("cartpole", "biped3link", "ur5", "panda", "talos_arm", "solo12", "talos")


def scaling_robot(name: str):
    """The robot of a row of :data:`SCALING_ROBOTS`: the cart-pole (slider actuated), the 3-link biped, or
    an ``example-robot-data`` model."""
    from ...model.catalogue import project_urdf
    from ...model.robot import Robot

    if name == "cartpole":
        return Robot.from_urdf(project_urdf("cartpole"), ["slider"])
    if name == "biped3link":
        from ...systems.biped import model as biped

        return biped.make_robot()
    return Robot.from_example_robot_data(name, load_visuals=False)


def _timed_row(robot, N: int, dt: float, repeats: int, setup) -> dict:
    """NVC's and iLQR's iterations on one problem, timed in alternation
    (:func:`alternating_medians_ms`), and the floor; a refused iLQR update is recorded, not raised."""
    nvc = nvc_update(robot, N, dt, setup)
    floor = python_floor_ms(robot, setup[1], setup[2], dt, max(3, repeats // 2))

    def row(t: float, t_ilqr=None, fp=None, error=None) -> dict:
        return {"nvc_ms": t, "floor_ms": floor, "ratio": t / floor, "ilqr_ms": t_ilqr, "ilqr_forward_per_it": fp,
                "nvc_ilqr_ratio": None if t_ilqr is None else t / t_ilqr, "ilqr_error": error}

    try:
        ilqr, finish = ilqr_update(robot, N, dt, setup)
    except SolverError as exc:
        return row(median_ms(nvc, repeats) / ITERATIONS, error=str(exc))
    t, t_ilqr = (m / ITERATIONS for m in alternating_medians_ms([nvc, ilqr], repeats))
    try:
        return row(t, t_ilqr, finish())
    except SolverError as exc:
        return row(t, error=str(exc))


#: the paper's claim checked in table B: an NVC iteration costs at most this fraction of an iLQR one
CLAIMED_NVC_ILQR = 0.5


def bench_scaling(repeats: int = 20, *, horizons=(100, 200, 440, 1000, 2000), robots=SCALING_ROBOTS,
                  python_path: bool = True, progress: bool = False) -> dict:
    """NVC and our iLQR per iteration against N (cart-pole) and against nv (N = 200), on the
    same problem per row (:func:`scaling_problem`), dt = 5 ms (at 10 ms the zero-torque
    rollout of talos_arm's light wrist diverges)."""
    cart = scaling_robot("cartpole")
    by_n = []
    for N in horizons:
        if progress:
            print(f"  cartpole N = {N} ...", file=sys.stderr, flush=True)
        setup = scaling_problem(cart, N, 0.005)
        row = {"N": N, **_timed_row(cart, N, 0.005, repeats, setup),
               "generated_step": setup[0].discretization.uses_generated}
        row["us_per_step"] = 1e3 * row["nvc_ms"] / N
        if python_path:
            row["nvc_python_ms"] = nvc_iteration_ms(cart, N, 0.005, max(3, repeats // 4), backend="python")[0]
        by_n.append(row)
    by_model = []
    for name in robots:
        if progress:
            print(f"  {name} ...", file=sys.stderr, flush=True)
        robot = scaling_robot(name)
        setup = scaling_problem(robot, 200, MODEL_DT)
        row = {"robot": name, "nv": robot.nv, "nu": robot.nu, **_timed_row(robot, 200, MODEL_DT, max(3, repeats // 2), setup),
               "generated_step": setup[0].discretization.uses_generated}
        by_model.append(row)
    slope = np.polyfit([r["N"] for r in by_n], [r["nvc_ms"] for r in by_n], 1)
    return {"machine": machine_line(), "iterations_per_update": ITERATIONS, "by_horizon": by_n,
            "by_model": by_model, "claimed_nvc_ilqr_max": CLAIMED_NVC_ILQR,
            "linear_fit_ms": {"per_step_us": 1e3 * float(slope[0]), "offset_ms": float(slope[1])}}


def _ilqr_cells(r: dict) -> str:
    step = {True: "gen", False: "pin"}.get(r.get("generated_step"), "-")
    if r.get("ilqr_ms") is None:
        return f" {'failed':>10s} {'-':>6s} {'-':>9s} {step:>5s}"
    return f" {r['ilqr_ms']:10.3f} {r['ilqr_forward_per_it']:6.2f} {r['nvc_ilqr_ratio']:9.3f} {step:>5s}"


def format_scaling(res: dict) -> str:
    """The two tables of :func:`bench_scaling`; failed iLQR rows are listed with their reason."""
    ilqr_head = f" {'iLQR [ms]':>10s} {'fwd/it':>6s} {'NVC/iLQR':>9s} {'step':>5s}"
    lines = [f"nvc-pin bench scaling: {res['machine']}",
             "A. cart-pole, dt = 0.005 s: time per iteration against N"]
    py = "nvc_python_ms" in res["by_horizon"][0]
    lines.append(f"{'N':>6s} {'NVC [ms]':>10s}" + (f" {'NVC py [ms]':>12s}" if py else "")
                 + f" {'floor [ms]':>11s} {'NVC/floor':>10s} {'us/step':>8s}" + ilqr_head)
    for r in res["by_horizon"]:
        lines.append(f"{r['N']:6d} {r['nvc_ms']:10.3f}" + (f" {r['nvc_python_ms']:12.3f}" if py else "")
                     + f" {r['floor_ms']:11.3f} {r['ratio']:10.2f} {r['us_per_step']:8.2f}" + _ilqr_cells(r))
    fit = res["linear_fit_ms"]
    lines.append(f"linear fit (NVC): {fit['per_step_us']:.2f} us per step + {fit['offset_ms']:.3f} ms")
    lines.append(f"B. N = 200, dt = {MODEL_DT} s: time per iteration against model size")
    lines.append(f"{'robot':>14s} {'nv':>4s} {'nu':>4s} {'NVC [ms]':>10s} {'floor [ms]':>11s} {'NVC/floor':>10s}"
                 + ilqr_head)
    for r in res["by_model"]:
        lines.append(f"{r['robot']:>14s} {r['nv']:4d} {r['nu']:4d} {r['nvc_ms']:10.3f} {r['floor_ms']:11.3f} "
                     f"{r['ratio']:10.2f}" + _ilqr_cells(r))
    claim = res.get("claimed_nvc_ilqr_max", CLAIMED_NVC_ILQR)
    timed = [r for r in res["by_model"] if r.get("nvc_ilqr_ratio") is not None]
    over = [f"{r['robot']} ({r['nvc_ilqr_ratio']:.2f})" for r in timed if r["nvc_ilqr_ratio"] > claim]
    lines.append(f"NVC/iLQR <= {claim} (an NVC iteration at most half an iLQR one): holds on "
                 f"{len(timed) - len(over)} of {len(timed)} timed models" + (f"; not on {', '.join(over)}" if over else ""))
    lines.append(f"iLQR iteration = derivative sweep + Riccati backward pass with box QP + forward pass(es) "
                 f"(fwd/it: mean per iteration), {res.get('iterations_per_update', ITERATIONS)} accepted "
                 "iterations per timed update; NVC and iLQR updates timed in alternation")
    lines.append("step: gen = NVC and iLQR both on the model's generated step (nvc_pin.backends.generated): NVC's costates by "
                 "its vector-Jacobian products, iLQR's Jacobians generated where their C is small enough "
                 "(generated.JAC_MAX_BYTES), else Pinocchio's derivatives at the generated states; pin = both on "
                 "Pinocchio's compiled algorithms (a model the generator does not take); the floor is bare Pinocchio "
                 "calls in either case")
    for r in res["by_horizon"] + res["by_model"]:
        if r.get("ilqr_error"):
            lines.append(f"iLQR failed on {r.get('robot', 'cartpole')}"
                         + (f" N = {r['N']}" if "N" in r else "") + f": {r['ilqr_error']}")
    return "\n".join(lines)

