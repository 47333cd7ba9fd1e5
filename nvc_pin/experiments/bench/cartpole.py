"""``nvc-pin bench cartpole``: one control update of the cart-pole against iLQR and Crocoddyl.

The cart-pole in closed loop from theta0 = pi on a plant that is not the controllers' model
(default ``PlantSpec()``: RK4 with 5 substeps per 5 ms period), one update per control step,
every row saying whether it inverted. The rows (:func:`cartpole_setting`): the robust NVC
(``CartPoleParams()``: T = 1 s, N = 200, R_u = 0.2, LQR terminal weight P, pre-stabilised
rollout), NVC on Table II's setting (``CartPoleParams.paper()``, which does not invert off its own
model), our box-iLQR (one backward/forward pass per step) on the robust NVC's problem, and, when an
interpreter with Crocoddyl is given, Crocoddyl's BoxFDDP MPC (1 iteration per step, its best warm
start, one thread) on the same problem and an RK4 plant of its own with the same formulas
(``benchmarks/peers/cartpole_runner.py`` of the source repository, found by
:func:`~nvc_pin.experiments.bench.peer.peer_runner`; the peer's ``J`` of a reference control sequence
and its plant's state are checked against ours before its time is used). The controllers run in alternating rounds so that
a change of the machine's load hits all of them alike; each round's median per control step is
recorded, and the table gives the median over rounds, the median of the per-round ratios, and
whether the criterion holds: the robust NVC's median update at most 1/3 of Crocoddyl's and at
most 1/2 of our iLQR's (:data:`CRITERION_MIN_RATIO`). Beside them: the floors, one rollout plus
one derivative sweep of the robust horizon with bare Pinocchio calls in a Python loop, and
Crocoddyl's ``ShootingProblem.calc + calcDiff`` (C++).

Our controllers run on the model's generated step where it can be made
(:mod:`nvc_pin.backends.generated`; NVC's costates by vector-Jacobian products), both NVC and iLQR
alike, and also on Pinocchio's algorithms alone (``name@pinocchio``).

Times are wall-clock [ms]; these machines are noisy, so quote ratios from one run.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Sequence
from types import ModuleType
from typing import Literal, NamedTuple, get_args

import numpy as np

from ...exceptions import InvalidParameter
from ...sim.statistics import time_stats_ms
from .timing import machine_line, python_floor_ms

#: our controllers (base names) of ``nvc-pin bench cartpole``; ``"<base>@pinocchio"`` runs one on
#: Pinocchio's compiled algorithms instead of the generated step
CartPoleBase = Literal["nvc", "nvc-paper", "ilqr"]
#: a row of ours: a base name, alone (the generated step) or with ``@pinocchio``
CartPoleRow = Literal["nvc", "nvc-paper", "ilqr", "nvc@pinocchio", "nvc-paper@pinocchio", "ilqr@pinocchio"]
#: the Crocoddyl rows: ``"crocoddyl"`` on the robust problem, ``"crocoddyl-paper"`` on Table II's
CrocoddylCase = Literal["crocoddyl", "crocoddyl-paper"]
CARTPOLE_BASES: tuple[str, ...] = get_args(CartPoleBase)
#: the default rows of ours
CARTPOLE_CONTROLLERS: tuple[CartPoleRow, ...] = ("nvc", "nvc-paper", "ilqr", "nvc@pinocchio", "ilqr@pinocchio")
CROCODDYL_CASES: tuple[str, ...] = get_args(CrocoddylCase)
#: what the criterion of the cart-pole bench asks: the robust NVC's median update at most 1/3 of
#: Crocoddyl's and at most 1/2 of our iLQR's, i.e. these ratios (row / "nvc") at least
CRITERION_MIN_RATIO = {"crocoddyl": 3.0, "ilqr": 2.0}


def cartpole_setting(name: CartPoleRow | CrocoddylCase, *, u_max: float = 20.0):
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


def cartpole_update_ms(name: CartPoleRow, duration: float, *, u_max: float = 20.0, plant=None) -> dict:
    """Closed loop of our controller ``name`` (:func:`cartpole_setting`) from theta0 = pi for
    ``duration`` [s] on ``plant`` (a :class:`~nvc_pin.sim.plants.PlantSpec`, default ``PlantSpec()``:
    RK4, 5 substeps per period): per-update median / p90 [ms], whether it inverted (``None``
    below 2 s), the plant's record and on which step it ran."""
    from ...sim.closed_loop import simulate
    from ...sim.plants import PlantSpec
    from ...systems.cartpole import cartpole_controller, initial_state, inversion_outcome

    kind, p = cartpole_setting(name, u_max=u_max)
    if kind is None:
        raise InvalidParameter("controller", name, "one of ours (" + ", ".join(CARTPOLE_CONTROLLERS) + ")")
    spec = plant or PlantSpec()
    ctl = cartpole_controller(kind, p)
    robot = ctl.problem.robot
    x0 = initial_state(robot, np.pi)
    res = simulate(ctl, x0, duration, plant=spec.build(robot, ctl.dt), progress=False, **spec.sim_options())
    ms = time_stats_ms(res.compute_times)
    out = inversion_outcome(res) if duration >= 2.0 else {"success": None, "converged_at": None}
    return {"median_ms": ms["median"], "p90_ms": ms["p90"], "steps": int(np.size(res.compute_times)),
            "inverted": out["success"], "converged_at": out["converged_at"], "status": res.status_text,
            "plant": res.plant_record(),
            "generated_step": bool(ctl.problem.discretization.uses_generated)}


class _Peer(NamedTuple):
    """The Crocoddyl rows of one bench: the runner module (:func:`~nvc_pin.experiments.bench.peer.peer_runner`),
    the interpreter, the peer's plant ``(scheme, substeps)``, and per row its :class:`~nvc_pin.ControlProblem`
    and the problem file handed to the peer."""

    runner: ModuleType
    python: str
    plant: tuple[str, int]
    problems: dict
    files: dict


def _row_settings(duration: float, rounds: int, controllers: Sequence[str], croc: Sequence[str],
                  u_max: float) -> dict:
    """``{row: (controller, params)}`` of every row (:func:`cartpole_setting`), after checking the options."""
    if not (isinstance(rounds, int) and rounds >= 1):
        raise InvalidParameter("rounds", rounds, "an integer >= 1")
    if not duration > 0:
        raise InvalidParameter("duration", duration, "a time > 0 [s]")
    for n in croc:
        if n not in CROCODDYL_CASES:
            raise InvalidParameter("crocoddyl case", n, "one of " + ", ".join(CROCODDYL_CASES))
    settings = {n: cartpole_setting(n, u_max=u_max) for n in list(controllers) + list(croc)}
    for n in controllers:
        if settings[n][0] is None:
            raise InvalidParameter("controllers", n, "one of ours; the Crocoddyl rows come with croc_python")
    return settings


def _peer_round(peer: _Peer, name: str, duration: float, spec, robot, dt: float, u_max: float) -> dict:
    """One closed loop of the Crocoddyl peer on row ``name``, its agreement with our problem and
    our plant (``spec`` built for ``robot`` at ``dt`` [s]) checked."""
    res = peer.runner.crocoddyl_round(peer.python, duration, peer.files[name], peer.plant, u_max)
    if duration < 2.0:  # as for ours: no verdict on less than a swing-up and a second
        res["inverted"] = res["converged_at"] = None
    res["agreement_check"] = peer.runner.check_agreement(peer.problems[name], spec.build(robot, dt), res["agreement"], u_max)
    return res


def _run_rounds(names: list[str], peer: _Peer | None, problem, spec, *, rounds: int, duration: float,
                u_max: float, repeats: int, progress: bool) -> tuple[dict, list[float], dict]:
    """``(per_round, floors, agreement)``: every row's result per round (rows in turn within a
    round), the Python floor [ms] of each round, and the peer's agreement per Crocoddyl row."""
    from ...systems.cartpole import initial_state

    robot, N, dt = problem.robot, problem.N, problem.dt
    per_round: dict[str, list[dict]] = {n: [] for n in names}
    floors, agreement = [], {}
    x0 = initial_state(robot, np.pi)
    for r in range(rounds):
        for n in names:
            if progress:
                print(f"  round {r + 1}/{rounds}: {n} ...", file=sys.stderr, flush=True)
            if peer is not None and n in peer.problems:
                res = _peer_round(peer, n, duration, spec, robot, dt, u_max)
                agreement[n] = res["agreement_check"]
            else:
                res = cartpole_update_ms(n, duration, u_max=u_max, plant=spec)
            per_round[n].append(res)
        floors.append(python_floor_ms(robot, x0, np.zeros((N, robot.nu)), dt, max(5, repeats // 5)))
    return per_round, floors, agreement


def _row(rs: list[dict], N: int, params) -> dict:
    """A row of the table from its rounds: medians over rounds [ms], the per-round values, the verdict."""
    inv = [r["inverted"] for r in rs]
    row = {"median_ms": float(np.median([r["median_ms"] for r in rs])),
           "round_medians_ms": [r["median_ms"] for r in rs],
           "p90_ms": float(np.median([r["p90_ms"] for r in rs])), "round_p90s_ms": [r["p90_ms"] for r in rs],
           "inverted": None if None in inv else all(inv), "round_inverted": inv,
           "converged_at": rs[0]["converged_at"], "generated_step": rs[0].get("generated_step"),
           "N": N, "setting": "table2" if params.terminal_R is None else "robust"}
    if "solve_median_ms" in rs[0]:  # Crocoddyl: its solve alone, without the warm start
        row["round_solve_medians_ms"] = [r["solve_median_ms"] for r in rs]
    return row


def _ratios(names: list[str], per_round: dict) -> tuple[dict, dict, dict]:
    """``(ratios, round_ratios, criterion)``: each row's median update over the robust NVC's (the
    median of the per-round ratios, and those), iLQR over NVC on Pinocchio's algorithms, and
    whether :data:`CRITERION_MIN_RATIO` holds."""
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
    return ratios, round_ratios, criterion


def _problem_record(problem, p, duration: float) -> dict:
    """The robust problem of the table (its ``N``, step [s], horizon [s], limit [N], weights) and the run."""
    return {"N": problem.N, "dt_s": problem.dt, "horizon_s": problem.horizon, "u_max_N": p.u_max,
            "Q_diag": np.diag(problem.cost_model.Q).tolist(), "R_u": p.R_u, "terminal_R": p.terminal_R,
            "P": problem.cost_model.P.tolist(), "duration_s": duration, "theta0_rad": float(np.pi)}


def _crocoddyl_record(per_round: dict, croc: list[str], agreement: dict) -> dict:
    """The peer's floor [ms], terminal node [us], versions, plant, model check, agreement per row,
    largest warm-start gap per row and warm start, from its first row's rounds."""
    first = per_round[croc[0]][0]
    return {"floor_crocoddyl_calc_calcDiff_ms": float(np.median([r["floor_calc_calcDiff_ms"] for r in per_round[croc[0]]])),
            "crocoddyl_terminal_calc_calcDiff_us": first.get("terminal_calc_calcDiff_us"),
            "crocoddyl_versions": first["versions"], "crocoddyl_plant": first.get("plant"),
            "crocoddyl_check_model": first.get("check_model"), "crocoddyl_agreement": agreement,
            "crocoddyl_max_warmstart_gap": {n: per_round[n][0].get("max_warmstart_gap") for n in croc},
            "crocoddyl_warm_start": first.get("warm_start")}


def bench_cartpole(duration: float = 6.0, rounds: int = 3, *,
                   controllers: Sequence[CartPoleRow] = CARTPOLE_CONTROLLERS, croc_python: str | None = None,
                   repeats: int = 100, progress: bool = True, plant=None,
                   crocoddyl_cases: Sequence[CrocoddylCase] = ("crocoddyl",), u_max: float = 20.0) -> dict:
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
        PeerNotFound: ``croc_python`` is set but the peer's runner is not there (an installed wheel:
            the peer is tooling of the source repository, :mod:`nvc_pin.experiments.bench.peer`).
        PeerError: the peer failed, or does not solve the same problem on the same plant
            (``check_agreement`` of ``benchmarks/peers/cartpole_runner.py``).
    """
    from ...sim.plants import PlantSpec
    from ...systems.cartpole import cartpole_problem
    from ..common import plant_record
    from .peer import peer_runner

    spec = plant or PlantSpec()
    croc = list(crocoddyl_cases) if croc_python else []
    settings = _row_settings(duration, rounds, controllers, croc, u_max)
    names = list(controllers) + croc
    runner = peer_runner() if croc else None
    croc_plant = runner.peer_plant(spec) if croc else None
    _, p = cartpole_setting("nvc", u_max=u_max)
    problem = cartpole_problem(p)
    plant_rec = plant_record(spec, p)
    machine = machine_line()
    with tempfile.TemporaryDirectory() as tmp:
        peer = None
        if croc:
            peer = _Peer(runner, croc_python, croc_plant, {}, {})
            for n in croc:
                peer.problems[n] = problem if n == "crocoddyl" else cartpole_problem(settings[n][1])
                peer.files[n] = os.path.join(tmp, f"{n}.json")
                runner.peer_spec(peer.problems[n], n).write(peer.files[n])
        per_round, floors, agreement = _run_rounds(names, peer, problem, spec, rounds=rounds, duration=duration,
                                                   u_max=u_max, repeats=repeats, progress=progress)
    rows = {}
    for n, (_, params) in settings.items():
        N = peer.problems[n].N if n in croc else int(round(params.horizon / params.ts))
        rows[n] = _row(per_round[n], N, params)
    ratios, round_ratios, criterion = _ratios(names, per_round)
    out = {"machine": machine, "load_average_end": list(os.getloadavg()),
           "problem": _problem_record(problem, p, duration),
           "plant": plant_rec, "rounds": rounds, "controllers": rows, "ratios": ratios, "round_ratios": round_ratios,
           "criterion": criterion, "floor_python_ms": float(np.median(floors)), "floor_N": problem.N}
    if croc:
        out.update(_crocoddyl_record(per_round, croc, agreement))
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
    from ...sim.plants.record import format_plant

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
