"""Benchmarks behind ``nvc-pin bench``: tables of medians measured in one run.

``cartpole``: the cart-pole in closed loop from theta0 = pi on a plant that is not the
controllers' model (default ``PlantSpec()``: RK4 with 5 substeps per 5 ms period), one update
per control step, every row saying whether it inverted. The rows (:func:`cartpole_setting`): the
robust NVC (``CartPoleParams()``: T = 1 s, N = 200, R_u = 0.2, LQR terminal weight P, pre-stabilised
rollout), NVC on Table II's setting (``CartPoleParams.paper()``, which does not invert off its own
model), our box-iLQR (one backward/forward pass per step) on the robust NVC's problem, and, when an
interpreter with Crocoddyl is given, Crocoddyl's BoxFDDP MPC (1 iteration per step, its best warm
start, one thread) on the same problem and an RK4 plant of its own with the same formulas
(:mod:`nvc_pin.experiments.bench.crocoddyl_peer`; the peer's ``J`` of a reference control sequence and its plant's state are
checked against ours before its time is used). The controllers run in alternating rounds so that
a change of the machine's load hits all of them alike; each round's median per control step is
recorded, and the table gives the median over rounds, the median of the per-round ratios, and
whether the criterion holds: the robust NVC's median update at most 1/3 of Crocoddyl's and at
most 1/2 of our iLQR's (:data:`CRITERION_MIN_RATIO`). Beside them: the floors, one rollout plus
one derivative sweep of the robust horizon with bare Pinocchio calls in a Python loop, and
Crocoddyl's ``ShootingProblem.calc + calcDiff`` (C++).

``scaling``: time per NVC iteration against the horizon N and against model size nv, each
beside the bare-Pinocchio floor of the same horizon and our box-constrained iLQR's time per
iteration on the same problem (derivative sweep + Riccati backward pass with box QP +
forward pass(es)), timed in alternation, with the ratio NVC/iLQR that the paper claims to be
at most 1/2.

Our controllers run on the model's generated step where it can be made
(:mod:`nvc_pin.backends.generated`; NVC's costates by vector-Jacobian products), both NVC and iLQR
alike; ``cartpole`` also times both on Pinocchio's algorithms alone (``name@pinocchio``).

Times are wall-clock [ms]; these machines are noisy, so quote ratios from one run.
"""

from __future__ import annotations

import datetime
import os
import platform
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter, SolverError
from .crocoddyl_peer import CROCODDYL_PYTHON_ENV, crocoddyl_python  # noqa: F401 (part of this API)


def machine_line() -> str:
    """One line: date, processor, cores, load average, Pinocchio, native status."""
    from ...backends import native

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
#: our controllers (base names) of ``nvc-pin bench cartpole``; ``"<base>@pinocchio"`` runs one on
#: Pinocchio's compiled algorithms instead of the generated step
CARTPOLE_BASES = ("nvc", "nvc-paper", "ilqr")
#: the default rows of ours
CARTPOLE_CONTROLLERS = ("nvc", "nvc-paper", "ilqr", "nvc@pinocchio", "ilqr@pinocchio")
#: the Crocoddyl rows: ``"crocoddyl"`` on the robust problem, ``"crocoddyl-paper"`` on Table II's
CROCODDYL_CASES = ("crocoddyl", "crocoddyl-paper")
#: what the criterion of the cart-pole bench asks: the robust NVC's median update at most 1/3 of
#: Crocoddyl's and at most 1/2 of our iLQR's, i.e. these ratios (row / "nvc") at least
CRITERION_MIN_RATIO = {"crocoddyl": 3.0, "ilqr": 2.0}


def cartpole_setting(name: str, u_max: float = 20.0):
    """``(controller, params)`` of a row of the cart-pole bench.

    ``"nvc"``: NVC, the robust default :class:`~nvc_pin.systems.cartpole.CartPoleParams`; ``"nvc-paper"``:
    NVC, Table II's :meth:`~nvc_pin.systems.cartpole.CartPoleParams.paper`; ``"ilqr"``: our box-iLQR, one
    backward/forward pass per control step, on the robust problem (same ``T``, ``Q``, ``R_u``,
    ``P``, limits and step as ``"nvc"``); ``"<name>@pinocchio"``: the same on Pinocchio's compiled
    algorithms; ``"crocoddyl"`` / ``"crocoddyl-paper"``: the problem the peer gets (controller ``None``).

    Raises:
        InvalidParameter: an unknown name (the message lists the valid ones).
    """
    from ...systems.cartpole import CartPoleParams

    base, at, backend = name.partition("@")
    valid = [b + s for b in CARTPOLE_BASES for s in ("", "@pinocchio")] + list(CROCODDYL_CASES)
    if (at and (backend != "pinocchio" or base not in CARTPOLE_BASES)) or (not at and base not in valid):
        raise InvalidParameter("controller", name, "one of " + ", ".join(valid))
    gen = False if backend else "auto"
    paper = base.endswith("-paper")
    p = CartPoleParams.paper(u_max=u_max, generated=gen) if paper else CartPoleParams(u_max=u_max, generated=gen)
    kind = None if base.startswith("crocoddyl") else ("ilqr" if base == "ilqr" else "nvc")
    return kind, p


def cartpole_update_ms(name: str, duration: float, u_max: float = 20.0, plant=None) -> dict:
    """Closed loop of our controller ``name`` (:func:`cartpole_setting`) from theta0 = pi for
    ``duration`` [s] on ``plant`` (a :class:`~nvc_pin.sim.plants.PlantSpec`, default ``PlantSpec()``:
    RK4, 5 substeps per period): per-update median / p90 [ms], whether it inverted (``None``
    below 2 s), the plant's record and on which step it ran."""
    from ...sim.closed_loop import simulate
    from ...sim.plants import PlantSpec
    from ...systems.cartpole import initial_state, inversion_outcome
    from ..common import make_cartpole_controller

    kind, p = cartpole_setting(name, u_max)
    if kind is None:
        raise InvalidParameter("controller", name, "one of ours (" + ", ".join(CARTPOLE_CONTROLLERS) + ")")
    spec = plant or PlantSpec()
    ctl = make_cartpole_controller(kind, p)
    robot = ctl.problem.robot
    x0 = initial_state(robot, np.pi)
    res = simulate(ctl, x0, duration, plant=spec.build(robot, ctl.dt), progress=False, **spec.sim_options())
    c = 1e3 * res.compute_times
    out = inversion_outcome(res) if duration >= 2.0 else {"success": None, "converged_at": None}
    return {"median_ms": float(np.median(c)), "p90_ms": float(np.percentile(c, 90)), "steps": int(c.size),
            "inverted": out["success"], "converged_at": out["converged_at"], "status": res.status,
            "plant": res.plant_record(),
            "generated_step": bool(ctl.problem.discretization.uses_generated)}


def bench_cartpole(duration: float = 6.0, rounds: int = 3, controllers=CARTPOLE_CONTROLLERS,
                   croc_python: str | None = None, repeats: int = 100, progress: bool = True, plant=None,
                   crocoddyl_cases=("crocoddyl",), u_max: float = 20.0) -> dict:
    """The cart-pole comparison (see the module docstring); a JSON-ready dict.

    Args:
        duration: closed-loop length per round [s]; rounds: alternating rounds.
        controllers: our rows (:func:`cartpole_setting`).
        croc_python: the interpreter of the Crocoddyl peer, or ``None`` (no Crocoddyl row).
        repeats: repeats of the Python floor (a fifth of them per round).
        plant: the :class:`~nvc_pin.sim.plants.PlantSpec` every closed loop runs on (default
            ``PlantSpec()``: RK4 with 5 substeps per period; the peer integrates the same).
        crocoddyl_cases: the Crocoddyl rows (:data:`CROCODDYL_CASES`) when ``croc_python`` is set.
        u_max: force limit [N].

    Raises:
        InvalidParameter: ``rounds < 1``, ``duration <= 0``, an unknown row, or a plant the peer
            does not have (checked before anything runs).
        PeerError: the peer failed, or does not solve the same problem on the same plant
            (:func:`~nvc_pin.experiments.bench.crocoddyl_peer.check_agreement`).
    """
    from ...sim.plants import PlantSpec
    from ...systems.cartpole import cartpole_problem, initial_state
    from ..common import plant_record
    from .crocoddyl_peer import check_agreement, crocoddyl_round, peer_plant, peer_spec

    if not (isinstance(rounds, int) and rounds >= 1):
        raise InvalidParameter("rounds", rounds, "an integer >= 1")
    if not duration > 0:
        raise InvalidParameter("duration", duration, "a time > 0 [s]")
    spec = plant or PlantSpec()
    croc = list(crocoddyl_cases) if croc_python else []
    for n in croc:
        if n not in CROCODDYL_CASES:
            raise InvalidParameter("crocoddyl case", n, "one of " + ", ".join(CROCODDYL_CASES))
    names = list(controllers) + croc
    settings = {n: cartpole_setting(n, u_max) for n in names}
    for n in controllers:
        if settings[n][0] is None:
            raise InvalidParameter("controllers", n, "one of ours; the Crocoddyl rows come with croc_python")
    croc_plant = peer_plant(spec) if croc else None
    _, p = cartpole_setting("nvc", u_max)
    problem = cartpole_problem(p)
    robot, N, dt = problem.robot, problem.N, problem.dt
    plant_rec = plant_record(spec, p)
    machine = machine_line()
    per_round: dict[str, list[dict]] = {n: [] for n in names}
    floors = []
    agreement = {}
    x0 = initial_state(robot, np.pi)
    with tempfile.TemporaryDirectory() as tmp:
        problem_files, croc_problems = {}, {}
        for n in croc:
            croc_problems[n] = problem if n == "crocoddyl" else cartpole_problem(settings[n][1])
            problem_files[n] = os.path.join(tmp, f"{n}.json")
            peer_spec(croc_problems[n], n).write(problem_files[n])
        for r in range(rounds):
            for n in names:
                if progress:
                    print(f"  round {r + 1}/{rounds}: {n} ...", file=sys.stderr, flush=True)
                if n in croc:
                    res = crocoddyl_round(croc_python, duration, problem_files[n], croc_plant, u_max)
                    if duration < 2.0:  # as for ours: no verdict on less than a swing-up and a second
                        res["inverted"] = res["converged_at"] = None
                    res["agreement_check"] = check_agreement(croc_problems[n], spec.build(robot, dt),
                                                             res["agreement"], u_max)
                    agreement[n] = res["agreement_check"]
                else:
                    res = cartpole_update_ms(n, duration, u_max, spec)
                per_round[n].append(res)
            floors.append(python_floor_ms(robot, x0, np.zeros((N, robot.nu)), dt, max(5, repeats // 5)))
    rows = {}
    for n in names:
        rs = per_round[n]
        inv = [r["inverted"] for r in rs]
        rows[n] = {"median_ms": float(np.median([r["median_ms"] for r in rs])),
                   "round_medians_ms": [r["median_ms"] for r in rs],
                   "p90_ms": float(np.median([r["p90_ms"] for r in rs])), "round_p90s_ms": [r["p90_ms"] for r in rs],
                   "inverted": None if None in inv else all(inv), "round_inverted": inv,
                   "converged_at": rs[0]["converged_at"], "generated_step": rs[0].get("generated_step"),
                   "N": (croc_problems[n].N if n in croc else int(round(settings[n][1].horizon / settings[n][1].ts))),
                   "setting": "table2" if settings[n][1].terminal_R is None else "robust"}
        if "solve_median_ms" in rs[0]:  # Crocoddyl: its solve alone, without the warm start
            rows[n]["round_solve_medians_ms"] = [r["solve_median_ms"] for r in rs]
    ratios, round_ratios = {}, {}

    def ratio(a: str, b: str) -> None:
        if a in names and b in names:
            rr = [x["median_ms"] / y["median_ms"] for x, y in zip(per_round[a], per_round[b])]
            ratios[f"{a}/{b}"], round_ratios[f"{a}/{b}"] = float(np.median(rr)), rr

    for n in names:
        if n != "nvc":
            ratio(n, "nvc")
    ratio("ilqr@pinocchio", "nvc@pinocchio")
    criterion = {}
    for n, need in CRITERION_MIN_RATIO.items():
        key = f"{n}/nvc"
        if key in ratios:
            criterion[key] = {"ratio": ratios[key], "required_at_least": need, "holds": ratios[key] >= need}
    out = {"machine": machine, "load_average_end": list(os.getloadavg()),
           "problem": {"N": N, "dt_s": dt, "horizon_s": problem.horizon, "u_max_N": p.u_max,
                       "Q_diag": np.diag(problem.cost_model.Q).tolist(), "R_u": p.R_u, "terminal_R": p.terminal_R,
                       "P": problem.cost_model.P.tolist(), "duration_s": duration, "theta0_rad": float(np.pi)},
           "plant": plant_rec, "rounds": rounds, "controllers": rows, "ratios": ratios, "round_ratios": round_ratios,
           "criterion": criterion, "floor_python_ms": float(np.median(floors)), "floor_N": N}
    if croc:
        first = per_round[croc[0]][0]
        out["floor_crocoddyl_calc_calcDiff_ms"] = float(np.median(
            [r["floor_calc_calcDiff_ms"] for r in per_round[croc[0]]]))
        out["crocoddyl_terminal_calc_calcDiff_us"] = first.get("terminal_calc_calcDiff_us")
        out["crocoddyl_versions"] = first["versions"]
        out["crocoddyl_plant"] = first.get("plant")
        out["crocoddyl_check_model"] = first.get("check_model")
        out["crocoddyl_agreement"] = agreement
        out["crocoddyl_max_warmstart_gap"] = {n: per_round[n][0].get("max_warmstart_gap") for n in croc}
        out["crocoddyl_warm_start"] = first.get("warm_start")
    return out


#: row labels of :func:`format_cartpole`
CARTPOLE_LABELS = {
    "nvc": "NVC robust (CartPoleParams())", "nvc-paper": "NVC Table II (.paper())",
    "ilqr": "iLQR box, 1 pass/step (ours)", "nvc@pinocchio": "NVC robust, Pinocchio's algorithms",
    "nvc-paper@pinocchio": "NVC Table II, Pinocchio's algorithms",
    "ilqr@pinocchio": "iLQR, Pinocchio's algorithms", "crocoddyl": "Crocoddyl BoxFDDP 1 it (C++)",
    "crocoddyl-paper": "Crocoddyl BoxFDDP 1 it, Table II",
}


def format_cartpole(res: dict) -> str:
    """The table of :func:`bench_cartpole`."""
    from ...cli.plant import format_plant

    pr = res["problem"]
    lines = [f"nvc-pin bench cartpole: {res['machine']}",
             f"robust problem: T = {pr['horizon_s']} s (N = {pr['N']}), dt = {pr['dt_s']} s, Q = diag{tuple(pr['Q_diag'])}, "
             f"R_u = {pr['R_u']}, terminal P = LQR (terminal_R = {pr['terminal_R']}), |u| <= {pr['u_max_N']} N; "
             "Table II rows: T = 2.2 s (N = 440), Q only",
             f"plant: {format_plant(res['plant'])}; {pr['duration_s']} s closed loop from theta0 = pi, one update per "
             f"control step, {res['rounds']} alternating rounds",
             f"{'per control update':36s} {'N':>4s} {'median [ms]':>12s} {'p90 [ms]':>9s} {'rounds [ms]':>20s} "
             f"{'inverted':>9s} {'at [s]':>7s}"]
    gen = [CARTPOLE_LABELS.get(n, n) for n, row in res["controllers"].items() if row.get("generated_step")]
    if gen:
        lines.insert(3, "on the generated step (nvc_pin.backends.generated): " + ", ".join(gen) + "; the others on "
                     "Pinocchio's compiled algorithms (or Crocoddyl's)")
    for n, row in res["controllers"].items():
        rounds = " ".join(f"{m:.2f}" for m in row["round_medians_ms"])
        inv = "-" if row["inverted"] is None else ("yes" if row["inverted"] else "no")
        at = "-" if row["converged_at"] is None else f"{row['converged_at']:.2f}"
        lines.append(f"{CARTPOLE_LABELS.get(n, n):36s} {row['N']:4d} {row['median_ms']:12.3f} {row['p90_ms']:9.3f} "
                     f"{rounds:>20s} {inv:>9s} {at:>7s}")
    lines.append(f"{'floor: rollout + sweep, Python':36s} {res['floor_N']:4d} {res['floor_python_ms']:12.3f}")
    if "floor_crocoddyl_calc_calcDiff_ms" in res:
        lines.append(f"{'floor: Crocoddyl calc + calcDiff':36s} {res['floor_N']:4d} "
                     f"{res['floor_crocoddyl_calc_calcDiff_ms']:12.3f}")
        lines.append(f"Crocoddyl: warm start {res.get('crocoddyl_warm_start')}, 1 iteration per step, one thread, "
                     f"{res['crocoddyl_versions'].get('crocoddyl')} beside pin {res['crocoddyl_versions'].get('pin')}")
        us = res.get("crocoddyl_terminal_calc_calcDiff_us")
        if us is not None:
            lines.append(f"Crocoddyl's terminal node (1/2 e^T P e, a Python residual): {us:.1f} us per calc + calcDiff")
        for n, a in res.get("crocoddyl_agreement", {}).items():
            lines.append(f"{n} solves our problem on our plant: J of the reference controls {a['J_crocoddyl']:.10g} "
                         f"(ours {a['J_ours']:.10g}, rel. err {a['J_rel_err']:.1e}), plant state err "
                         f"{a['plant_max_abs_err']:.1e}")
    for k, v in res["ratios"].items():
        rr = " ".join(f"{x:.2f}" for x in res["round_ratios"][k])
        lines.append(f"ratio {k} (median of per-round ratios): {v:.2f}  [rounds: {rr}]")
    for k, c in res.get("criterion", {}).items():
        lines.append(f"criterion {k} >= {c['required_at_least']:g}: {c['ratio']:.2f}, "
                     + ("holds" if c["holds"] else "does NOT hold"))
    load = ", ".join(f"{v:.2f}" for v in res["load_average_end"])
    lines.append(f"load average at the end: {load}")
    return "\n".join(lines)


# --------------------------------------------------------------- scaling
#: iterations per timed update in :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms`
ITERATIONS = 5


def scaling_problem(robot, N: int, dt: float, native: bool = True, generated: bool | str = "auto"):
    """``(problem, x0, V)``: the random goal-reaching problem of ``N`` steps of ``dt`` [s] that
    both :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms` time (fixed seed: the same
    goal, ``Q = P = 1``, initial state and default control ``V = 0`` for every call), on the
    model's generated step where it can be made (``generated``, see :class:`SemiImplicitEuler`)."""
    from ...dynamics.discretization import SemiImplicitEuler
    from ...model.manifold import StateManifold
    from ...ocp.cost import QuadraticCost
    from ...ocp.problem import ControlProblem

    rng = np.random.default_rng(0)
    S = StateManifold(robot)
    cost = QuadraticCost(robot, Q=1.0, x_goal=S.random_state(rng, 0.0), P=1.0, native=native)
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
    from ...control import NVC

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
    (:class:`~nvc_pin.control.baselines.ilqr.ILQR`, compiled passes when they build, the robot's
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
    from ...control.baselines.ilqr import ILQR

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
