"""Benchmarks behind ``nvc-pin bench``: tables of medians measured in one run.

``cartpole``: the Table II cart-pole (N = 440, dt = ts = 5 ms, |u| <= 20 N) in closed loop
from theta0 = pi, one iteration per control step, for NVC, our iLQR ("limited") and, when
an interpreter with Crocoddyl is given, Crocoddyl's BoxFDDP MPC with its best warm start
(:mod:`nvc_pin.peers`). The controllers run in alternating rounds so that a change of the
machine's load hits all of them alike; each round's median per control step is recorded,
and the table gives the median over rounds and the median of the per-round ratios. Beside
them: the floors, one rollout plus one derivative sweep of the horizon with bare Pinocchio
calls in a Python loop, and Crocoddyl's ``ShootingProblem.calc + calcDiff`` (C++).

``scaling``: time per NVC iteration against the horizon N and against model size nv, each
beside the bare-Pinocchio floor of the same horizon and our box-constrained iLQR's time per
iteration on the same problem (derivative sweep + Riccati backward pass with box QP +
forward pass(es)), timed in alternation, with the ratio NVC/iLQR that the paper claims to be
at most 1/2.

Our controllers run on the model's generated step where it can be made
(:mod:`nvc_pin.generated`; NVC's costates by vector-Jacobian products), both NVC and iLQR
alike; ``cartpole`` also times both on Pinocchio's algorithms alone (``name@pinocchio``).

Times are wall-clock [ms]; these machines are noisy, so quote ratios from one run.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

from .exceptions import InvalidParameter, PeerError, SolverError

#: environment variable naming a Python interpreter that has Crocoddyl (optional peer)
CROCODDYL_PYTHON_ENV = "NVC_PIN_CROCODDYL_PYTHON"


def machine_line() -> str:
    """One line: date, processor, cores, load average, Pinocchio, native status."""
    from . import native

    nat = "yes" if native.load() is not None else native.status()["reason"]
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, load average {load}, pin {pin.__version__}, native loops: {nat}")


def median_ms(f, repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``f()`` [ms] over ``repeats`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        f()
    ts = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        f()
        ts[i] = time.perf_counter() - t0
    return 1e3 * float(np.median(ts))


def alternating_medians_ms(fs, repeats: int) -> list[float]:
    """Median wall time [ms] of each of ``fs`` over ``repeats`` rounds that call them in turn,
    so that a change of the machine's speed during the measurement hits all of them alike."""
    ts = np.empty((repeats, len(fs)))
    for i in range(repeats):
        for j, f in enumerate(fs):
            t0 = time.perf_counter()
            f()
            ts[i, j] = time.perf_counter() - t0
    return [1e3 * float(m) for m in np.median(ts, axis=0)]


# ------------------------------------------------------------------ floors
def python_floor_ms(robot, x0: np.ndarray, U: np.ndarray, dt: float, repeats: int) -> float:
    """One rollout (``pin.aba`` + ``pin.integrate`` per step) plus one derivative sweep
    (``pin.computeABADerivatives`` + ``pin.integrate``) of ``len(U)`` steps in a tight
    Python loop [ms]: what any Python controller that rolls out and differentiates pays."""
    model, data = robot.model, robot.model.createData()
    tau = U @ robot.actuation.T
    nq = robot.nq

    def sweeps():
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            v = v + dt * pin.aba(model, data, q, v, tau[k])
            q = pin.integrate(model, q, dt * v)
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            pin.computeABADerivatives(model, data, q, v, tau[k])
            v = v + dt * data.ddq
            q = pin.integrate(model, q, dt * v)

    return median_ms(sweeps, repeats)


# ------------------------------------------------------------- cart-pole
def cartpole_update_ms(name: str, duration: float, u_max: float = 20.0) -> dict:
    """Closed loop of controller ``name`` (``"nvc"``, ``"nvc-verbatim"`` = Algorithm I without
    the step memory, or ``"ilqr"``; ``"<name>@pinocchio"``: the same on Pinocchio's compiled
    algorithms instead of the generated step) on Table II from theta0 = pi for ``duration``
    [s]: per-update median / p90 [ms], whether it inverted and which step it used."""
    from .cartpole import CartPoleParams, initial_state, inversion_outcome
    from .experiments.common import make_cartpole_controller
    from .simulate import simulate

    base, _, backend = name.partition("@")
    if backend not in ("", "pinocchio"):
        raise InvalidParameter("controller", name, 'a name, or a name + "@pinocchio"')
    p = CartPoleParams(u_max=u_max, generated=False if backend else "auto")
    ctl = (make_cartpole_controller("nvc", p, step_memory=False) if base == "nvc-verbatim"
           else make_cartpole_controller(base, p))
    x0 = initial_state(ctl.problem.robot, np.pi)
    res = simulate(ctl, x0, duration, progress=False)
    c = 1e3 * res.compute_times
    out = inversion_outcome(res) if duration >= 2.0 else {"success": None, "converged_at": None}
    return {"median_ms": float(np.median(c)), "p90_ms": float(np.percentile(c, 90)), "steps": int(c.size),
            "inverted": out["success"], "converged_at": out["converged_at"],
            "generated_step": bool(getattr(ctl.problem.discretization, "uses_generated", False))}


def crocoddyl_python(explicit: str | None = None) -> str | None:
    """The interpreter that runs the Crocoddyl peer: ``explicit``, else ``$NVC_PIN_CROCODDYL_PYTHON``,
    else this one if it imports ``crocoddyl``; ``None`` when there is none."""
    path = explicit or os.environ.get(CROCODDYL_PYTHON_ENV)
    if path:
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            raise InvalidParameter("crocoddyl-python", path, "the path of a Python interpreter that has crocoddyl")
        return path
    try:
        import crocoddyl  # noqa: F401
    except ImportError:
        return None
    return sys.executable


def crocoddyl_round(python: str, duration: float, u_max: float = 20.0) -> dict:
    """One closed loop of the Crocoddyl peer (BoxFDDP, 1 iteration per step, ``stdvec``
    warm start, one thread) in a subprocess; its own per-step medians and floor [ms]."""
    from .peers import CROCODDYL_CARTPOLE
    from .robots import project_urdf

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "croc.json")
        cmd = [python, CROCODDYL_CARTPOLE, str(project_urdf("cartpole")), "--nthreads", "1", "--umax", str(u_max),
               "--warm-starts", "stdvec", "--repeats", "1", "--no-unlimited", "--duration", str(duration),
               "--json", out]
        env = dict(os.environ, OMP_NUM_THREADS="1")
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise PeerError(f"the Crocoddyl peer failed ({python}): {tail}")
        with open(out, encoding="utf-8") as fh:
            info = json.load(fh)
    case = info["cases"][0]
    fl = info["floor"][str(u_max)]
    return {"median_ms": case["total"]["median_ms"], "p90_ms": case["total"]["p90_ms"],
            "solve_median_ms": case["solve"]["median_ms"], "inverted": case["inverted"],
            "converged_at": case["t_inverted_s"], "floor_calc_calcDiff_ms": fl["calc_calcDiff_median_ms"],
            "versions": info["versions"]}


#: the controllers of ``nvc-pin bench cartpole`` (see :func:`cartpole_update_ms`)
CARTPOLE_CONTROLLERS = ("nvc", "nvc-verbatim", "ilqr", "nvc@pinocchio", "ilqr@pinocchio")


def bench_cartpole(duration: float = 6.0, rounds: int = 3, controllers=CARTPOLE_CONTROLLERS,
                   croc_python: str | None = None, repeats: int = 100, progress: bool = True) -> dict:
    """The cart-pole comparison (see the module docstring); a JSON-ready dict."""
    from .cartpole import CartPoleParams, cartpole_nvc, initial_state

    if rounds < 1:
        raise InvalidParameter("rounds", rounds, "an integer >= 1")
    if not duration > 0:
        raise InvalidParameter("duration", duration, "a time > 0 [s]")
    names = list(controllers) + (["crocoddyl"] if croc_python else [])
    per_round: dict[str, list[dict]] = {n: [] for n in names}
    floors = []
    p = CartPoleParams()
    ctl = cartpole_nvc(p)
    robot, N, dt = ctl.problem.robot, ctl.problem.N, ctl.problem.dt
    x0 = initial_state(robot, np.pi)
    U = np.zeros((N, robot.nu))
    for r in range(rounds):
        for n in names:
            if progress:
                print(f"  round {r + 1}/{rounds}: {n} ...", file=sys.stderr, flush=True)
            res = crocoddyl_round(croc_python, duration) if n == "crocoddyl" else cartpole_update_ms(n, duration)
            per_round[n].append(res)
        floors.append(python_floor_ms(robot, x0, U, dt, max(5, repeats // 5)))
    rows = {}
    for n in names:
        meds = [r["median_ms"] for r in per_round[n]]
        rows[n] = {"median_ms": float(np.median(meds)), "round_medians_ms": meds,
                   "p90_ms": float(np.median([r["p90_ms"] for r in per_round[n]])),
                   "inverted": per_round[n][0]["inverted"], "converged_at": per_round[n][0]["converged_at"],
                   "generated_step": per_round[n][0].get("generated_step")}
    ratios = {}

    def ratio(a: str, b: str) -> None:
        if a in names and b in names:
            ratios[f"{a}/{b}"] = float(np.median([x["median_ms"] / y["median_ms"]
                                                  for x, y in zip(per_round[a], per_round[b])]))

    for n in names:
        if n != "nvc":
            ratio(n, "nvc")
    ratio("ilqr@pinocchio", "nvc@pinocchio")
    out = {"machine": machine_line(), "problem": {"N": N, "dt_s": dt, "u_max_N": p.u_max, "duration_s": duration},
           "rounds": rounds, "controllers": rows, "ratios": ratios,
           "floor_python_ms": float(np.median(floors))}
    if croc_python:
        out["floor_crocoddyl_calc_calcDiff_ms"] = float(np.median(
            [r["floor_calc_calcDiff_ms"] for r in per_round["crocoddyl"]]))
        out["crocoddyl_versions"] = per_round["crocoddyl"][0]["versions"]
    return out


def format_cartpole(res: dict) -> str:
    """The table of :func:`bench_cartpole`."""
    pr = res["problem"]
    lines = [f"nvc-pin bench cartpole: {res['machine']}",
             f"Table II cart-pole, N = {pr['N']}, dt = {pr['dt_s']} s, |u| <= {pr['u_max_N']} N, "
             f"{pr['duration_s']} s closed loop from theta0 = pi, 1 iteration per control step, "
             f"{res['rounds']} alternating rounds",
             f"{'per control update':34s} {'median [ms]':>12s} {'p90 [ms]':>9s} {'rounds [ms]':>24s} {'inverted':>9s}"]
    label = {"nvc": "NVC (step memory)", "nvc-verbatim": "NVC (Algorithm I verbatim)", "ilqr": "iLQR limited (ours)",
             "nvc@pinocchio": "NVC, Pinocchio's algorithms", "ilqr@pinocchio": "iLQR, Pinocchio's algorithms",
             "crocoddyl": "Crocoddyl BoxFDDP MPC (C++)"}
    gen = [label.get(n, n) for n, row in res["controllers"].items() if row.get("generated_step")]
    if gen:
        lines.insert(2, "on the generated step (nvc_pin.generated): " + ", ".join(gen) + "; the others on "
                     "Pinocchio's compiled algorithms (or Crocoddyl's)")
    for n, row in res["controllers"].items():
        rounds = " ".join(f"{m:.2f}" for m in row["round_medians_ms"])
        inv = "-" if row["inverted"] is None else ("yes" if row["inverted"] else "no")
        lines.append(f"{label.get(n, n):34s} {row['median_ms']:12.3f} {row['p90_ms']:9.3f} {rounds:>24s} {inv:>9s}")
    lines.append(f"{'floor: rollout + sweep, Python':34s} {res['floor_python_ms']:12.3f}")
    if "floor_crocoddyl_calc_calcDiff_ms" in res:
        lines.append(f"{'floor: Crocoddyl calc + calcDiff':34s} {res['floor_crocoddyl_calc_calcDiff_ms']:12.3f}")
    for k, v in res["ratios"].items():
        lines.append(f"ratio {k} (median of per-round ratios): {v:.2f}")
    return "\n".join(lines)


# --------------------------------------------------------------- scaling
#: iterations per timed update in :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms`
ITERATIONS = 5


def scaling_problem(robot, N: int, dt: float, native: bool = True, generated: bool | str = "auto"):
    """``(problem, x0, V)``: the random goal-reaching problem of ``N`` steps of ``dt`` [s] that
    both :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms` time (fixed seed: the same
    goal, ``Q = P = 1``, initial state and default control ``V = 0`` for every call), on the
    model's generated step where it can be made (``generated``, see :class:`SemiImplicitEuler`)."""
    from .cost import QuadraticCost
    from .discretization import SemiImplicitEuler
    from .manifold import StateManifold
    from .problem import ControlProblem

    rng = np.random.default_rng(0)
    S = StateManifold(robot)
    cost = QuadraticCost(robot, Q=1.0, x_goal=S.random_state(rng, 0.0), P=1.0)
    if not native:
        cost._native = None
    disc = SemiImplicitEuler(robot, dt, native=native, generated=generated)
    problem = ControlProblem(robot, cost, N * dt, dt, discretization=disc)
    x0 = S.random_state(rng, 0.1)
    V = np.zeros((N, robot.nu))
    return problem, x0, V


def nvc_iteration_ms(robot, N: int, dt: float, repeats: int, native: bool = True,
                     setup=None) -> tuple[float, float]:
    """``(NVC iteration, Python floor)`` [ms] on a random goal-reaching problem of ``N`` steps.

    One NVC iteration = discrete adjoint + eq. (8) + one line-search candidate (a tiny
    ``gamma`` makes the full step acceptable, so every iteration does the same work). On
    Pinocchio's algorithms the candidate is evaluated by a derivative sweep that the next
    iteration's adjoint reuses; on the generated step by a rollout, and the next iteration's
    adjoint rolls out again and runs the vector-Jacobian products. The time is the mean over
    ``ITERATIONS`` iterations of one update, the first of which also pays a full adjoint.

    Args:
        setup: ``(problem, x0, V)`` of :func:`scaling_problem` to time on (built here when ``None``).

    Raises:
        SolverError: the update does not run ``ITERATIONS`` accepted iterations.
    """
    problem, x0, V = scaling_problem(robot, N, dt, native) if setup is None else setup
    update = nvc_update(robot, N, dt, (problem, x0, V))
    t_it = median_ms(update, repeats) / ITERATIONS
    return t_it, python_floor_ms(robot, x0, V, dt, max(3, repeats // 2))


def nvc_update(robot, N: int, dt: float, setup):
    """The timed NVC update of :func:`nvc_iteration_ms` as a function of no argument, checked
    once (:class:`SolverError` when it does not run ``ITERATIONS`` accepted iterations)."""
    from .controllers import NVC

    problem, x0, V = setup
    ctl = NVC(problem, R=1.0, gamma=1e-9, max_backtracks=0, iterations=ITERATIONS)
    _, info = ctl.improve(x0, V)
    if not (info.accepted and info.iterations == ITERATIONS and np.isfinite(info.J)):
        raise SolverError(f"the timed NVC update on {robot.name!r} (N = {N}, dt = {dt} s) did not run "
                          f"{ITERATIONS} accepted iterations (status {info.status!r}, J = {info.J}): "
                          "a smaller dt keeps its rollout finite")
    return lambda: ctl.improve(x0, V)


def ilqr_iteration_ms(robot, N: int, dt: float, repeats: int, setup=None) -> tuple[float, float]:
    """``(iLQR iteration [ms], forward passes per iteration)`` of our box-constrained iLQR
    (:class:`~nvc_pin.controllers.ilqr.ILQR`, compiled passes when they build, the robot's
    limits) on the problem of :func:`nvc_iteration_ms`.

    One iLQR iteration = derivative sweep of the horizon (step Jacobians and cost derivatives)
    + Riccati backward pass with the box-QP feedforward + forward pass(es) of the line search.
    The timed update is ``mode="unlimited"`` with ``tol = 0``, capped at ``ITERATIONS``
    iterations, from a reset controller (``mu = mu_init``), so every call does the same work;
    the time is the median update over ``ITERATIONS``.

    Args:
        setup: ``(problem, x0, V)`` of :func:`scaling_problem` (built here when ``None``).

    Raises:
        SolverError: an update (the warm-up and every timed one are checked) does not run
            ``ITERATIONS`` accepted iterations.
    """
    setup = scaling_problem(robot, N, dt) if setup is None else setup
    update, finish = ilqr_update(robot, N, dt, setup)
    t_it = median_ms(update, repeats, warmup=0) / ITERATIONS
    return t_it, finish()


def ilqr_update(robot, N: int, dt: float, setup):
    """``(update, finish)``: the timed iLQR update of :func:`ilqr_iteration_ms` as a function
    of no argument (its warm-up run and checked here), and ``finish()``, which checks every
    run since and returns the forward passes per iteration (:class:`SolverError` when an
    update did not run ``ITERATIONS`` accepted iterations)."""
    from .controllers.ilqr import ILQR

    class CountedILQR(ILQR):
        """ILQR that counts its accepted iterations and forward passes since :meth:`reset`."""

        def reset(self) -> None:
            super().reset()
            self.accepted_iterations = self.forward_passes = 0

        def iterate(self, *args, **kwargs):
            out = super().iterate(*args, **kwargs)
            self.accepted_iterations += bool(out[2])
            return out

        def forward_pass(self, *args, **kwargs):
            self.forward_passes += 1
            return super().forward_pass(*args, **kwargs)

    problem, x0, V = setup
    ctl = CountedILQR(problem, mode="unlimited", max_iterations=ITERATIONS, tol=0.0)
    runs = []

    def update() -> None:
        ctl.reset()
        info = ctl.improve(x0, V)[1]
        runs.append((ctl.accepted_iterations, ctl.forward_passes, info, ctl.mu))

    def finish() -> float:
        for accepted, _, info, mu in runs:
            if not (accepted == ITERATIONS == info.iterations and np.isfinite(info.J)):
                raise SolverError(f"the timed iLQR update on {robot.name!r} (N = {N}, dt = {dt} s) did not run "
                                  f"{ITERATIONS} accepted iterations ({accepted} accepted of {info.iterations}, "
                                  f"status {info.status!r}, J = {info.J}, mu = {mu:.3g})")
        return float(np.median([r[1] for r in runs])) / ITERATIONS

    update()  # the warm-up, checked before paying for the timed calls
    finish()
    return update, finish


#: step of the model-size table [s]
MODEL_DT = 0.005
SCALING_ROBOTS = ("cartpole", "biped3link", "ur5", "panda", "talos_arm", "solo12", "talos")


def _scaling_robot(name: str):
    from .robot import Robot
    from .robots import project_urdf

    if name == "cartpole":
        return Robot.from_urdf(project_urdf("cartpole"), ["slider"])
    if name == "biped3link":
        from . import biped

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


def bench_scaling(repeats: int = 20, horizons=(100, 200, 440, 1000, 2000), robots=SCALING_ROBOTS,
                  python_path: bool = True, progress: bool = False) -> dict:
    """NVC and our iLQR per iteration against N (cart-pole) and against nv (N = 200), on the
    same problem per row (:func:`scaling_problem`), dt = 5 ms (at 10 ms the zero-torque
    rollout of talos_arm's light wrist diverges)."""
    cart = _scaling_robot("cartpole")
    by_n = []
    for N in horizons:
        if progress:
            print(f"  cartpole N = {N} ...", file=sys.stderr, flush=True)
        setup = scaling_problem(cart, N, 0.005)
        row = {"N": N, **_timed_row(cart, N, 0.005, repeats, setup),
               "generated_step": setup[0].discretization.uses_generated}
        row["us_per_step"] = 1e3 * row["nvc_ms"] / N
        if python_path:
            row["nvc_python_ms"] = nvc_iteration_ms(cart, N, 0.005, max(3, repeats // 4), native=False)[0]
        by_n.append(row)
    by_model = []
    for name in robots:
        if progress:
            print(f"  {name} ...", file=sys.stderr, flush=True)
        robot = _scaling_robot(name)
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
    lines.append("step: gen = NVC and iLQR both on the model's generated step (nvc_pin.generated): NVC's costates by "
                 "its vector-Jacobian products, iLQR's Jacobians generated where their C is small enough "
                 "(generated.JAC_MAX_BYTES), else Pinocchio's derivatives at the generated states; pin = both on "
                 "Pinocchio's compiled algorithms (a model the generator does not take); the floor is bare Pinocchio "
                 "calls in either case")
    for r in res["by_horizon"] + res["by_model"]:
        if r.get("ilqr_error"):
            lines.append(f"iLQR failed on {r.get('robot', 'cartpole')}"
                         + (f" N = {r['N']}" if "N" in r else "") + f": {r['ilqr_error']}")
    return "\n".join(lines)
