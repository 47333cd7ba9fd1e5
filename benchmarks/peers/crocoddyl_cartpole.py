#!/usr/bin/env python3
"""Crocoddyl peer benchmark: receding-horizon BoxFDDP on the cart-pole, on a plant that is not its model.

Runs inside the separate venv made by ``benchmarks/crocoddyl_env.sh`` (``crocoddyl==3.2.1`` beside
``pin==4.0.0``); it must not import ``nvc_pin`` (which needs pin 4.1, binary-incompatible with this
Crocoddyl wheel). What it shares with nvc_pin (the problem file, the plant, the reference controls)
is ``cartpole_contract.py`` beside this script, which needs only pinocchio and numpy.

Problem (all units SI: m, rad, s, N), ``--problem FILE`` (``nvc-pin bench cartpole`` writes it from
its own problem), default Table II:
    state x = (q, v), q = (x_c, cos th, sin th), v = (xdot_c, thdot); tangent error
    e = (pin.difference(q_goal, q), v - v_goal) with the goal upright at x_c = 0 at rest;
    J = sum_{k=0}^{N-1} dt (1/2 e_k^T Q e_k + 1/2 u_k^T R_u u_k) + 1/2 e_N^T P e_N on
    (x_c, th, xdot_c, thdot). In Crocoddyl: a ``ResidualModelState`` with
    ``ActivationModelWeightedQuad(diag Q)`` (weight 1) and a ``ResidualModelControl`` with
    ``ActivationModelWeightedQuad(R_u)`` (weight 1) in the running model, which
    ``IntegratedActionModelEuler(dam, dt)`` multiplies by dt; ``1/2 e_N^T P e_N`` in the terminal
    model (``IntegratedActionModelEuler(dam, 0.0)``, not multiplied) as ``1/2 |L^T e_N|^2`` with
    ``P = L L^T`` (:class:`TerminalResidual`). Table II: T = 2.2 s, dt = 5 ms (N = 440),
    Q = diag(2e4, 3e4, 0, 0), no control or terminal cost. The robust problem of ``nvc-pin bench``:
    T = 1 s (N = 200), the same Q, R_u = 0.2, P of the discrete LQR at the upright.
    Model: semi-implicit Euler v' = v + dt aba(q, v, tau), q' = q (+) dt v' (Crocoddyl's
    IntegratedActionModelEuler, checked below to rounding); |u_cart| <= u_max, hinge unactuated.

Plant (``--plant rk4|euler``, ``--plant-substeps``, default RK4 x 5): ``substeps`` steps of the
continuous dynamics ``pin.aba`` per control period with tau = (clip(u_0), 0), the formulas of
nvc_pin's RK4 (``cartpole_contract.plant_step``); ``--plant euler --plant-substeps 1`` is the
controller's own model (no mismatch). ``nvc-pin bench`` checks the peer's ``J`` of a reference
control sequence and its plant's state after it against its own (``agreement`` in the JSON).

Actuation: ``ActuationModelFull`` (nu = 2) with the box [0, 0] on the hinge torque. With a feasible
warm start (``is_feasible=True``) BoxFDDP's box-QP clamps the hinge control, and one iteration gives
exactly (0.0 difference, checked by ``--check-actuation``) the controls of a cart-only actuation model
(a Python ``ActuationModelAbstract`` with nu = 1; Crocoddyl 3.2.1 has no C++ actuation with a constant
selection matrix), while the latter calls back into Python at every node (slower, see the check). With
an infeasible warm start BoxFDDP falls back to unconstrained FDDP gains that treat the hinge torque as
free: the cart controls then differ (by up to the whole range) from the cart-only model, i.e. the
full-actuation trick is only correct with feasible warm starts. Hence the warm start below is feasible.

Closed loop: run for ``--duration`` seconds from theta = pi at rest; each control step (ts = dt)
re-solves from the measured state, warm-started by the previous solution shifted by one step:
``solver.us`` (a reference to the solver's std::vector) shifted in place, ``xs = problem.rollout(us)``
from the measured state, ``is_feasible=True``, and the regularisation carried over
(``init_reg = solver.preg`` of the previous solve). On a plant that is not the model this is the best
of the warm starts tried (docs/PITFALLS.md, "Crocoddyl": lists, a rollout of lists, and in-place
shifts without the rollout, with or without the regularisation reset).

Crocoddyl 3.2.1 facts found on the way (checked in this venv):
  * ``solver.xs`` / ``solver.us`` return the solver's internal std::vectors by reference: mutating them
    mutates the solver's state (used here on purpose; copy if you keep them). There is no ``shiftedXs``.
  * ``solve(xs, us, maxiter, is_feasible, init_reg)``: the solver never detects feasibility itself;
    ``is_feasible=False`` switches BoxFDDP's box-QP off for that iteration (see above). ``init_reg``
    defaults to reg_min = 1e-9; pass the previous ``solver.preg`` to carry it over.
  * The IntegratedActionModelEuler takes its default box from the URDF effort limits (+-20 N, and [0, 0]
    for the hinge, whose effort is 0), so ``has_control_limits`` is already true; set u_lb/u_ub for 5 N.
  * ``problem.nthreads`` defaults to 2 here and does change calc/calcDiff (OpenMP), although setting it
    prints "multithreading support is not enabled". With other processes on the 2 cores, nthreads = 2
    made calc + calcDiff ~10x slower (19.7 ms vs 1.8 ms): run with ``--nthreads 1``.
  * In a Python actuation model ``data.dtau_du`` (2x1) appears as a 1-D array.
  * An activation's Hessian ``data.Arr`` is a diagonal matrix (a full one is truncated to its diagonal),
    and ``ActivationModelWeightedQuad`` takes a vector: a full weight needs a residual ``L^T e``. In a
    Python residual, ``data.Rx[:, :] = ...`` does not reach the data (assign ``data.Rx = ...``), and
    ``state.Jdiff(...)[0]`` taken from a temporary reads freed memory.

Usage (from the repo root):
    /work/venv-croc/bin/python benchmarks/peers/crocoddyl_cartpole.py [urdf] [--problem FILE] [--plant rk4]
        [--duration 15] [--json out.json]
    (``nvc-pin bench cartpole --crocoddyl-python /work/venv-croc/bin/python`` runs it beside NVC)
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Literal, get_args

import cartpole_contract as contract  # benchmarks/peers/, the script's folder (pinocchio and numpy only)
import crocoddyl
import numpy as np
import pinocchio as pin

#: the cart-pole URDF nvc_pin ships (nvc_pin/urdf/)
URDF = Path(__file__).resolve().parents[2] / "nvc_pin" / "urdf" / "cartpole.urdf"
#: the warm start of the closed loop (see the module's notes); ``--warm-starts`` names it
WarmStart = Literal["stdvec-rollout"]
WARM_STARTS = get_args(WarmStart)


# --------------------------------------------------------------------------- problem


def load_model(urdf: Path) -> pin.Model:
    """Pinocchio model of the cart-pole (nq = 3, nv = 2).

    Raises:
        ValueError: the URDF is not a cart-pole (a prismatic cart and a continuous hinge).
    """
    model = pin.buildModelFromUrdf(str(urdf))
    if (model.nq, model.nv) != (3, 2):
        raise ValueError(f"{urdf}: nq = {model.nq}, nv = {model.nv}; the cart-pole has nq = 3, nv = 2")
    return model


class CartOnlyActuation(crocoddyl.ActuationModelAbstract):
    """tau = (u, 0): a force (N) on the cart only, nu = 1. Only used by ``--check-actuation``."""

    def __init__(self, state):
        crocoddyl.ActuationModelAbstract.__init__(self, state, 1)

    def calc(self, data, x, u):
        data.tau[0] = u[0]
        data.tau[1] = 0.0

    def calcDiff(self, data, x, u):
        # eigenpy maps the 2x1 dtau_du to a 1-D array
        data.dtau_du[0] = 1.0
        data.dtau_du[1] = 0.0

    def commands(self, data, x, tau):
        data.u[0] = tau[0]


class TerminalResidual(crocoddyl.ResidualModelAbstract):
    """``r = L^T e`` with ``P = L L^T`` and ``e = x (-) x_goal``, so that Crocoddyl's quadratic
    activation ``1/2 |r|^2`` is ``1/2 e^T P e`` for a full ``P``: ``ActivationModelWeightedQuad``
    takes a diagonal only, and an activation's Hessian ``Arr`` is diagonal in Crocoddyl 3.2.1.
    Python, at the terminal node only (one ``calc`` per rollout, one ``calcDiff`` per iteration;
    its cost is measured by :func:`floor`)."""

    def __init__(self, state, model: pin.Model, x_goal: np.ndarray, L: np.ndarray, nu: int):
        crocoddyl.ResidualModelAbstract.__init__(self, state, L.shape[1], nu, True, True, False)
        self.model = model
        self.q_goal, self.v_goal = x_goal[: model.nq].copy(), x_goal[model.nq :].copy()
        self.LT = np.ascontiguousarray(L.T)
        self.D = np.eye(2 * model.nv)

    def calc(self, data, x, u=None):
        nq = self.model.nq
        data.r[:] = self.LT @ np.concatenate([pin.difference(self.model, self.q_goal, x[:nq]), x[nq:] - self.v_goal])

    def calcDiff(self, data, x, u=None):
        nq, nv = self.model.nq, self.model.nv
        self.D[:nv, :nv] = pin.dDifference(self.model, self.q_goal, x[:nq], pin.ARG1)
        data.Rx = self.LT @ self.D  # assigned whole: an in-place write to data.Rx does not reach the data


def psd_factor(P: np.ndarray) -> np.ndarray:
    """``L`` (n, r) with ``L L^T = P`` for a symmetric positive semidefinite ``P`` (zero modes dropped)."""
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    keep = w > 1e-14 * max(1.0, float(w.max()))
    return V[:, keep] * np.sqrt(w[keep])


def build_problem(model: pin.Model, u_max: float, x0: np.ndarray, cart_only: bool = False,
                  nthreads: int | None = None, spec: contract.CartPoleSpec | None = None):
    """The shooting problem of ``spec`` (default Table II, :func:`contract.table2`).

    Running models: ``dt (1/2 e^T Q e + 1/2 u^T R u)`` (Crocoddyl's ``IntegratedActionModelEuler``
    multiplies the differential cost by its step), ``R = diag(R_u, R_u)`` under full actuation
    (the hinge's control is boxed to 0, so its weight changes no feasible cost). Terminal model: the
    differential cost unscaled (``IntegratedActionModelEuler(dam, 0.0)`` at the terminal node),
    ``1/2 e_N^T P e_N`` through :class:`TerminalResidual`, or no cost when ``P`` is ``None``.

    ``u_max`` [N] bounds the cart force; the hinge torque is boxed to [0, 0] (full actuation) or absent
    (``cart_only``). Returns (problem, running_model).

    Raises:
        ValueError: a ``Q`` or ``R_u`` that is not diagonal (Crocoddyl's weighted activation is).
    """
    spec = spec or contract.table2(model)
    for name, W in (("Q", spec.Q), ("R_u", spec.R_u)):
        if W is not None and np.count_nonzero(W - np.diag(np.diag(W))):
            raise ValueError(f"{name} must be diagonal for Crocoddyl's ActivationModelWeightedQuad, got {W.tolist()}")
    state = crocoddyl.StateMultibody(model)
    actuation = CartOnlyActuation(state) if cart_only else crocoddyl.ActuationModelFull(state)
    nu = actuation.nu
    x_goal = np.asarray(spec.x_goal, dtype=float)
    costs = crocoddyl.CostModelSum(state, nu)
    costs.addCost(
        "state",
        crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelWeightedQuad(np.diag(spec.Q).copy()),
                                    crocoddyl.ResidualModelState(state, x_goal, nu)),
        1.0,
    )
    if spec.R_u is not None and np.any(spec.R_u):
        r = np.full(nu, float(spec.R_u[0, 0]))
        costs.addCost("control", crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelWeightedQuad(r),
                                                             crocoddyl.ResidualModelControl(state, nu)), 1.0)
    dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs)
    running = crocoddyl.IntegratedActionModelEuler(dam, spec.dt)
    lb = np.array([-u_max]) if cart_only else np.array([-u_max, 0.0])
    running.u_lb = lb
    running.u_ub = -lb
    costs_t = crocoddyl.CostModelSum(state, nu)
    if spec.P is not None and np.any(spec.P):
        L = psd_factor(spec.P)
        costs_t.addCost("terminal", crocoddyl.CostModelResidual(
            state, crocoddyl.ActivationModelQuad(L.shape[1]), TerminalResidual(state, model, x_goal, L, nu)), 1.0)
    dam_t = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs_t)
    terminal = crocoddyl.IntegratedActionModelEuler(dam_t, 0.0)
    problem = crocoddyl.ShootingProblem(x0, [running] * spec.N, terminal)
    if nthreads is not None:
        problem.nthreads = nthreads
    return problem, running


def x_start(model: pin.Model) -> np.ndarray:
    """theta = pi (hanging), x_c = 0, at rest."""
    return contract.x_hanging(model)


def theta_of(x) -> float:
    """Wrapped pole angle (rad), 0 = upright."""
    return math.atan2(x[2], x[1])


# --------------------------------------------------------------------------- checks


def check_model(model: pin.Model, n: int = 500, spec: contract.CartPoleSpec | None = None) -> dict:
    """Crocoddyl's dynamics, Euler step, running and terminal costs against pin.aba and the formulas
    of ``spec`` (max abs errors; relative for the costs and the terminal derivatives).

    Raises:
        SystemExit: an error above 1e-10 (a wrong pin / crocoddyl pairing, or a wrong weight mapping).
    """
    spec = spec or contract.table2(model)
    dt = spec.dt
    problem, running = build_problem(model, 20.0, x_start(model), spec=spec)
    dam, terminal = running.differential, problem.terminalModel
    dd, di, dterm = dam.createData(), running.createData(), terminal.createData()
    data = model.createData()
    rng = np.random.default_rng(0)
    Q = spec.Q
    R = 0.0 if spec.R_u is None else float(spec.R_u[0, 0])
    P = np.zeros((4, 4)) if spec.P is None else spec.P
    q_goal = spec.x_goal[:3]
    e_acc = e_step = e_cost = e_term = 0.0
    for _ in range(n):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-4, 4, 2))
        v = rng.uniform(-5, 5, 2)
        u = rng.uniform(-20, 20, 2)
        x = np.concatenate([q, v])
        dam.calc(dd, x, u)
        a = pin.aba(model, data, q, v, u)
        e_acc = max(e_acc, float(np.abs(dd.xout - a).max()))
        u_cart = np.array([u[0], 0.0])
        running.calc(di, x, u_cart)
        a = pin.aba(model, data, q, v, u_cart)
        v2 = v + dt * a
        e_step = max(e_step, float(np.abs(di.xnext - np.concatenate([pin.integrate(model, q, dt * v2), v2])).max()))
        e = np.concatenate([pin.difference(model, q_goal, q), v - spec.x_goal[3:]])
        c = dt * (0.5 * e @ Q @ e + 0.5 * R * u[0] ** 2)
        e_cost = max(e_cost, abs(di.cost - c) / max(1.0, c))
        terminal.calc(dterm, x)
        terminal.calcDiff(dterm, x)
        D = np.eye(4)
        D[:2, :2] = pin.dDifference(model, q_goal, q, pin.ARG1)
        ct, gx, Hxx = 0.5 * e @ P @ e, D.T @ P @ e, D.T @ P @ D
        scale = max(1.0, abs(ct), float(np.abs(Hxx).max()))
        e_term = max(e_term, float(abs(dterm.cost - ct)) / scale, float(np.abs(dterm.Lx - gx).max()) / scale,
                     float(np.abs(dterm.Lxx - Hxx).max()) / scale)
    out = {"max_abs_acc_err_vs_aba": e_acc, "max_abs_step_err_vs_symplectic_euler": e_step,
           "max_rel_cost_err": e_cost, "max_rel_terminal_err": e_term, "samples": n}
    if max(e_acc, e_step, e_cost, e_term) > 1e-10:
        raise SystemExit(f"Crocoddyl model check FAILED (wrong pin/crocoddyl pairing, or weights?): {out}")
    return out


def agreement(model: pin.Model, u_max: float, spec: contract.CartPoleSpec, plant: tuple[str, int]) -> dict:
    """What the bench compares with its own numbers (``cartpole_contract``): Crocoddyl's ``J`` of
    the rollout of the reference controls from hanging, and the plant's state after them."""
    problem, _ = build_problem(model, u_max, x_start(model), spec=spec)
    us = [np.array([u, 0.0]) for u in contract.reference_controls(spec.N, u_max)]
    xs = problem.rollout(us)
    J = float(problem.calc(xs, us))
    x_plant = contract.plant_reference(model, u_max, spec.dt, spec.N, *plant)
    return {"J_reference": J, "plant_reference_state": x_plant.tolist(), "steps": spec.N}


def check_actuation(model: pin.Model, nthreads: int | None = None, spec: contract.CartPoleSpec | None = None) -> dict:
    """One BoxFDDP iteration, full actuation + [0,0] hinge box vs cart-only actuation (max |du|, N)."""
    spec = spec or contract.table2(model)
    x0 = x_start(model)
    res, problems = {}, {}
    u_cart = [3.0 * math.sin(0.01 * k) for k in range(spec.N)]
    for cart_only in (False, True):
        problem, _ = build_problem(model, 20.0, x0, cart_only=cart_only, nthreads=nthreads, spec=spec)
        solver = crocoddyl.SolverBoxFDDP(problem)
        us = [np.array([u]) if cart_only else np.array([u, 0.0]) for u in u_cart]
        xs = problem.rollout(us)
        for feas in (True, False):
            solver.solve(xs, us, 1, feas, 1e-9)
            res[(cart_only, feas)] = np.array([u[0] for u in solver.us])
        problems["cart_only" if cart_only else "full_box"] = (problem, xs, us)
    t = {name: [] for name in problems}
    for _ in range(50):  # interleaved, so that a load change on the machine hits both alike
        for name, (problem, xs, us) in problems.items():
            t0 = time.perf_counter()
            problem.calc(xs, us)
            problem.calcDiff(xs, us)
            t[name].append(time.perf_counter() - t0)
    ms = {name: 1e3 * float(np.median(v)) for name, v in t.items()}
    return {
        "max_du_feasible_warmstart_N": float(np.abs(res[(False, True)] - res[(True, True)]).max()),
        "max_du_infeasible_warmstart_N": float(np.abs(res[(False, False)] - res[(True, False)]).max()),
        "calc_calcDiff_ms": ms,
    }


# --------------------------------------------------------------------------- closed loop


def shift_warm_start(solver, problem, x: np.ndarray):
    """``(xs, us, is_feasible)``: the previous solution shifted by one step for the measured state
    ``x`` (see the module's notes); sets ``problem.x0 = x``."""
    us = solver.us  # a reference to the solver's std::vector, shifted in place
    u_last = us[problem.T - 1].copy()
    del us[0]
    us.append(u_last)
    problem.x0 = x
    return problem.rollout(us), us, True


def prediction_gap(model: pin.Model, x_pred: np.ndarray, x: np.ndarray) -> float:
    """Distance between the state the solver predicted and the plant's (tangent norms of q and v added)."""
    return float(np.linalg.norm(pin.difference(model, x_pred[:3], x[:3])) + np.linalg.norm(x_pred[3:] - x[3:]))


def closed_loop(model, u_max, duration, maxiter=1, nthreads=None,
                spec: contract.CartPoleSpec | None = None, plant: tuple[str, int] = ("rk4", 5)) -> dict:
    """Receding-horizon BoxFDDP for ``duration`` s on the plant ``(scheme, substeps)``
    (:func:`contract.plant_step`). Times [s] per control step: solve, rest (warm start); the
    trajectory, iterations, step lengths, convergence and the largest :func:`prediction_gap`."""
    spec = spec or contract.table2(model)
    N, dt = spec.N, spec.dt
    data = model.createData()
    x = x_start(model)
    problem, running = build_problem(model, u_max, x, nthreads=nthreads, spec=spec)
    solver = crocoddyl.SolverBoxFDDP(problem)
    steps = int(round(duration / dt))
    log = {"t_solve": np.empty(steps), "t_rest": np.empty(steps), "traj": np.empty((steps + 1, 5)),
           "iters": np.empty(steps, dtype=int), "alpha": np.empty(steps), "converged": np.zeros(steps, dtype=bool)}
    log["traj"][0] = x
    ws_gap = 0.0  # max |diff(measured x0, predicted xs[1])|, tangent norm
    reg = None
    us0 = [np.zeros(running.nu)] * N
    xs0 = problem.rollout(us0)  # cold start: hanging at rest (a rollout, feasible)
    for k in range(steps):
        t0 = time.perf_counter()
        if k == 0:
            xs, us, feas = xs0, us0, True
        else:
            xs, us, feas = shift_warm_start(solver, problem, x)
        init_reg = 1e-9 if reg is None else reg
        t1 = time.perf_counter()
        ok = solver.solve(xs, us, maxiter, feas, init_reg)
        t2 = time.perf_counter()
        reg = solver.preg
        u0 = float(solver.us[0][0])
        t3 = time.perf_counter()
        log["t_rest"][k] = (t1 - t0) + (t3 - t2)
        log["t_solve"][k] = t2 - t1
        log["iters"][k] = solver.iter + 1 if ok else solver.iter  # iterations done
        log["alpha"][k] = solver.stepLength
        log["converged"][k] = ok
        x_pred = np.array(solver.xs[1])
        x = contract.plant_step(model, data, x, min(max(u0, -u_max), u_max), dt, *plant)
        ws_gap = max(ws_gap, prediction_gap(model, x_pred, x))
        log["traj"][k + 1] = x
        if not np.all(np.isfinite(x)):
            log["traj"] = log["traj"][: k + 2]
            break
    return {**log, "ws_gap": ws_gap, "steps": steps}


def inverted(traj: np.ndarray, dt: float = 0.005) -> tuple[bool, float | None]:
    """Success over the last second, and the first time (s) after which the criteria hold for good
    (``|theta| < 0.1`` rad, ``|thetadot| < 0.5`` rad/s, ``|x_c| < 0.5`` m, as nvc_pin's ``inverted_mask``)."""
    th = np.arctan2(traj[:, 2], traj[:, 1])
    good = (np.abs(th) < 0.1) & (np.abs(traj[:, 4]) < 0.5) & (np.abs(traj[:, 0]) < 0.5)
    last = int(round(1.0 / dt))
    ok = bool(good[-last:].all()) and bool(np.all(np.isfinite(traj)))
    bad = np.flatnonzero(~good)
    t_inv = None if not ok else (0.0 if bad.size == 0 else float((bad[-1] + 1) * dt))
    return ok, t_inv


def stats_ms(a: np.ndarray) -> dict:
    return {"median_ms": 1e3 * float(np.median(a)), "p90_ms": 1e3 * float(np.percentile(a, 90)),
            "mean_ms": 1e3 * float(np.mean(a)), "max_ms": 1e3 * float(np.max(a))}


def run_case(model, u_max, duration, warm, maxiter, repeats, nthreads, spec: contract.CartPoleSpec | None = None,
             plant: tuple[str, int] = ("rk4", 5)) -> dict:
    """Repeat a closed loop; per-repeat per-step statistics, medians across repeats."""
    spec = spec or contract.table2(model)
    reps = []
    ref = None
    same = True
    for _ in range(repeats):
        r = closed_loop(model, u_max, duration, maxiter, nthreads, spec, plant)
        if ref is None:
            ref = r
        else:
            same &= r["traj"].shape == ref["traj"].shape and bool(np.array_equal(r["traj"], ref["traj"]))
        tot = r["t_solve"] + r["t_rest"]
        reps.append({"total": stats_ms(tot), "solve": stats_ms(r["t_solve"]), "rest": stats_ms(r["t_rest"])})
    ok, t_inv = inverted(ref["traj"], spec.dt)
    med = {part: {key: float(np.median([rp[part][key] for rp in reps])) for key in reps[0][part]}
           for part in ("total", "solve", "rest")}
    th = np.arctan2(ref["traj"][:, 2], ref["traj"][:, 1])
    return {
        "u_max_N": u_max, "warm_start": warm, "maxiter": maxiter, "repeats": repeats,
        "duration_s": duration, "steps": ref["steps"], **med,
        "per_repeat": reps, "identical_trajectories": same,
        "inverted": ok, "t_inverted_s": t_inv,
        "final_state": {"x_c": float(ref["traj"][-1, 0]), "theta": float(th[-1]),
                        "xdot_c": float(ref["traj"][-1, 3]), "thetadot": float(ref["traj"][-1, 4])},
        "median_iters": float(np.median(ref["iters"])), "mean_iters": float(np.mean(ref["iters"])),
        "frac_converged": float(np.mean(ref["converged"])),
        "frac_full_step": float(np.mean(ref["alpha"] == 1.0)),
        # BoxFDDP tries alphas 1, 1/2, ..., 1/512: trials = log2(1/alpha) + 1 (10 also when none accepted)
        "mean_line_search_trials": float(np.mean(np.log2(1.0 / ref["alpha"]) + 1.0)),
        "max_warmstart_gap": ref["ws_gap"],
    }


def floor(model, u_max, repeats=200, nthreads=None, spec: contract.CartPoleSpec | None = None) -> dict:
    """problem.calc + problem.calcDiff over the horizon (one derivative pass), median ms; and the
    terminal node's calc + calcDiff alone [us] (the Python :class:`TerminalResidual` when ``P`` is set)."""
    spec = spec or contract.table2(model)
    x0 = x_start(model)
    problem, running = build_problem(model, u_max, x0, nthreads=nthreads, spec=spec)
    us = [np.array([u_max * math.sin(0.02 * k), 0.0]) for k in range(spec.N)]
    xs = problem.rollout(us)
    terminal, td = problem.terminalModel, problem.terminalModel.createData()
    t_cd, t_c, t_r, t_t = [], [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        problem.calc(xs, us)
        problem.calcDiff(xs, us)
        t1 = time.perf_counter()
        problem.calc(xs, us)
        t2 = time.perf_counter()
        problem.rollout(us)
        t3 = time.perf_counter()
        terminal.calc(td, xs[-1])
        terminal.calcDiff(td, xs[-1])
        t4 = time.perf_counter()
        t_cd.append(t1 - t0)
        t_c.append(t2 - t1)
        t_r.append(t3 - t2)
        t_t.append(t4 - t3)
    return {"calc_calcDiff_median_ms": 1e3 * float(np.median(t_cd)),
            "calc_median_ms": 1e3 * float(np.median(t_c)),
            "rollout_median_ms": 1e3 * float(np.median(t_r)),
            "terminal_calc_calcDiff_median_us": 1e6 * float(np.median(t_t)), "repeats": repeats}


# --------------------------------------------------------------------------- main


def versions() -> dict:
    from importlib import metadata
    out = {"python": platform.python_version()}
    for pkg in ("crocoddyl", "libcrocoddyl", "pin", "libpinocchio", "numpy", "eigenpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def parse_args(argv=None) -> argparse.Namespace:
    """The peer's command line (see the module's usage)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf", nargs="?", default=str(URDF), help=f"the cart-pole's URDF (default {URDF})")
    ap.add_argument("--problem", metavar="FILE",
                    help="the problem as JSON (cartpole_contract.CartPoleSpec: horizon_s, dt_s, Q, R_u, P, x_goal); "
                         "default Table II (T = 2.2 s, Q only)")
    ap.add_argument("--plant", choices=contract.PLANT_SCHEMES, default="rk4",
                    help="the plant's integrator of pin.aba: rk4 (default) or euler (semi-implicit; with "
                         "--plant-substeps 1 the controller's own model)")
    ap.add_argument("--plant-substeps", type=int, default=5, help="plant steps per control period (default 5)")
    ap.add_argument("--duration", type=float, default=15.0, help="closed-loop length, s")
    ap.add_argument("--umax", type=float, nargs="+", default=[20.0, 5.0], help="cart force limits, N")
    ap.add_argument("--warm-starts", nargs="+", default=list(WARM_STARTS), choices=WARM_STARTS)
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each 1-iteration closed loop")
    ap.add_argument("--unlimited-maxiter", type=int, default=50, help="iterations per step, reference run")
    ap.add_argument("--unlimited-repeats", type=int, default=1)
    ap.add_argument("--unlimited-warm-start", default=WARM_STARTS[0], choices=WARM_STARTS)
    ap.add_argument("--no-unlimited", action="store_true", help="skip the iterated-to-convergence reference run")
    ap.add_argument("--nthreads", type=int, default=None,
                    help="ShootingProblem.nthreads (default: Crocoddyl's, 2 here); 1 is the single-core "
                         "comparison and far more robust on a loaded machine (setting it prints a "
                         "misleading 'not enabled' warning)")
    ap.add_argument("--check-actuation", action="store_true", help="compare full+box with cart-only actuation")
    ap.add_argument("--json", help="write results to this file")
    args = ap.parse_args(argv)
    if args.plant_substeps < 1:
        ap.error(f"--plant-substeps {args.plant_substeps}: must be >= 1")
    if not args.duration > 0:
        ap.error(f"--duration {args.duration}: must be > 0 [s]")
    return args


def run_info(args: argparse.Namespace, model: pin.Model, spec: contract.CartPoleSpec,
             plant: tuple[str, int]) -> dict:
    """The record's header (machine, date, versions, problem, plant, URDF, load), printed in three lines."""
    nthreads_eff = build_problem(model, 20.0, x_start(model), nthreads=args.nthreads, spec=spec)[0].nthreads
    info = {
        "machine": {"processor": platform.processor(), "machine": platform.machine(),
                    "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "versions": versions(),
        "problem": {**spec.to_dict(), "source": args.problem or "Table II (built in)",
                    "actuation": "ActuationModelFull + [0,0] box on hinge", "nthreads": nthreads_eff},
        "plant": {"scheme": plant[0], "substeps": plant[1], "dt_s": spec.dt / plant[1]},
        "urdf": str(args.urdf),
        "loadavg_at_start": os.getloadavg(),
    }
    print(f"# Crocoddyl peer, cart-pole {spec.name or 'problem'}  ({info['date']})")
    print(f"machine: {info['machine']['processor'] or info['machine']['machine']}, cpu_count "
          f"{info['machine']['cpu_count']}; versions: " +
          ", ".join(f"{k} {v}" for k, v in info["versions"].items()))
    print(f"N = {spec.N}, dt = {spec.dt} s, R_u = {None if spec.R_u is None else spec.R_u.tolist()}, "
          f"terminal P: {'yes' if spec.P is not None else 'no'}, plant {plant[0]} x {plant[1]}, "
          f"problem.nthreads = {nthreads_eff}")
    return info


def run_checks(info: dict, args: argparse.Namespace, model: pin.Model, spec: contract.CartPoleSpec,
               plant: tuple[str, int]) -> None:
    """Add the model check, the agreement records, the actuation check (when asked) and the floors
    [ms] per force limit to ``info``, printing each."""
    info["check_model"] = check_model(model, spec=spec)
    print("model check vs pin.aba and the cost formulas:", info["check_model"])
    info["agreement"] = {str(u): agreement(model, u, spec, plant) for u in args.umax}
    if args.check_actuation:
        info["check_actuation"] = check_actuation(model, args.nthreads, spec)
        print("actuation check:", info["check_actuation"])

    info["floor"] = {str(u): floor(model, u, nthreads=args.nthreads, spec=spec) for u in args.umax}
    f0 = info["floor"][str(args.umax[0])]
    print(f"floor: calc+calcDiff {f0['calc_calcDiff_median_ms']:.3f} ms, calc {f0['calc_median_ms']:.3f} ms, "
          f"rollout {f0['rollout_median_ms']:.3f} ms, terminal node calc+calcDiff "
          f"{f0['terminal_calc_calcDiff_median_us']:.1f} us (median of {f0['repeats']})")


def run_cases(args: argparse.Namespace, model: pin.Model, spec: contract.CartPoleSpec,
              plant: tuple[str, int]) -> list[dict]:
    """Every closed loop asked for (:func:`run_case`): per force limit, each warm start with one
    iteration per step, then the iterated reference run; a row printed per case."""
    cases = []
    for u in args.umax:
        for w in args.warm_starts:
            cases.append(run_case(model, u, args.duration, w, 1, args.repeats, args.nthreads, spec, plant))
            _print_row(cases[-1], header=len(cases) == 1)
        if not args.no_unlimited:
            cases.append(run_case(model, u, args.duration, args.unlimited_warm_start, args.unlimited_maxiter,
                                  args.unlimited_repeats, args.nthreads, spec, plant))
            _print_row(cases[-1])
    return cases


def main(argv=None) -> int:
    args = parse_args(argv)
    model = load_model(Path(args.urdf))
    try:
        spec = contract.table2(model) if args.problem is None else contract.CartPoleSpec.read(args.problem)
    except (OSError, ValueError) as exc:
        raise SystemExit(f"--problem {args.problem}: {exc}") from None
    plant = (args.plant, args.plant_substeps)
    info = run_info(args, model, spec, plant)
    run_checks(info, args, model, spec, plant)
    info["cases"] = run_cases(args, model, spec, plant)
    info["loadavg_at_end"] = os.getloadavg()
    print("load average (1, 5, 15 min) at start / end:", info["loadavg_at_start"], info["loadavg_at_end"])
    if args.json:
        Path(args.json).write_text(json.dumps(info, indent=1))
        print("wrote", args.json)
    return 0


def _print_row(c: dict, header: bool = False) -> None:
    if header:
        print(f"{'u_max':>5} {'warm start':<16} {'it':>3} | {'total med':>9} {'p90':>6} | {'solve med':>9} "
              f"{'p90':>6} | {'rest med':>8} {'p90':>6} | {'inv':>3} {'t_inv':>6} | {'iters':>5} "
              f"{'conv':>5} {'a=1':>5} {'ls':>5} {'same':>4}")
    t_inv = "-" if c["t_inverted_s"] is None else f"{c['t_inverted_s']:.2f}"
    print(f"{c['u_max_N']:>5.0f} {c['warm_start']:<16} {c['maxiter']:>3} | {c['total']['median_ms']:>9.3f} "
          f"{c['total']['p90_ms']:>6.2f} | {c['solve']['median_ms']:>9.3f} {c['solve']['p90_ms']:>6.2f} | "
          f"{c['rest']['median_ms']:>8.3f} {c['rest']['p90_ms']:>6.3f} | {'yes' if c['inverted'] else 'no':>3} "
          f"{t_inv:>6} | {c['mean_iters']:>5.2f} {c['frac_converged']:>5.2f} {c['frac_full_step']:>5.2f} "
          f"{c['mean_line_search_trials']:>5.2f} {'y' if c['identical_trajectories'] else 'n':>4}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
