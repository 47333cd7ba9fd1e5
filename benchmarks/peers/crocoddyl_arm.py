#!/usr/bin/env python3
"""Crocoddyl peer benchmark: one BoxFDDP iteration per control update on an arm's tool-tracking problem.

Runs inside the separate venv made by ``benchmarks/crocoddyl_env.sh`` (``crocoddyl==3.2.1`` beside
``pin==4.0.0``); it must not import ``nvc_pin`` or ``mujoco`` (nvc_pin needs pin 4.1, with which this
Crocoddyl wheel is binary-incompatible). ``benchmarks/bench_arm_tracking.py`` writes the problem file
from nvc_pin's own ``arm_task`` controller and runs this script on it; all units SI (m, rad, s, N m).

Problem (nvc_pin's ``FramePoseCost`` on the ``"euler"`` discretization of a fixed-base arm):

* state ``x = (q, v)``, ``pin.buildModelFromUrdf(urdf)`` (flat: ``x (-) y = x - y``), actuation
  ``ActuationModelFull``; dynamics ``DifferentialActionModelFreeFwdDynamics`` (ABA) integrated by
  ``IntegratedActionModelEuler``: ``v' = v + dt a``, ``q' = q (+) dt v'``, nvc_pin's ``SemiImplicitEuler``;
* ``J = sum_{k<N} dt l(x_k, u_k) + m(x_N)``, one running model per node (each its own frame target):

  - frame: ``ResidualModelFramePlacement(T_k)`` (``log6(T_k^-1 M(q))``, linear part first) with
    ``ActivationModelWeightedQuad(w)``; the terminal frame weight ``w_N`` if non-zero (0 in arm_task);
  - posture: ``ResidualModelState(x_goal)`` with ``ActivationModelWeightedQuad(diag Q)`` (Q must be
    diagonal); terminal ``1/2 (x_N - x_goal)^T P (x_N - x_goal)``;
  - control: ``1/2 (u - u_ref)^T R_u (u - u_ref)``;
  - limits: nvc_pin's wall ``dt 1/2 sum_j w_j (q_j - clamp(q_j, lo_j, hi_j))^2`` on every state (the
    last one too, with weight ``dt``): ``ResidualModelState(0)`` with
    ``ActivationModelWeightedQuadraticBarrier(ActivationBounds(lo, hi), sqrt(w))``, exactly that term
    (that activation is ``1/2 |weights * d|^2``: it squares its weights, so it gets ``sqrt(w)``);

* torque box ``u_min <= u <= u_max`` on the running models: ``SolverBoxFDDP``.

Full matrices: Crocoddyl's activations have a DIAGONAL Hessian (``ActivationDataAbstract.Arr`` is an
``Eigen::DiagonalMatrix``; issue loco-3d/crocoddyl#901), and no C++ residual maps ``u - u_ref`` or
``x (-) x_goal`` through a matrix, so a full ``R_u`` or ``P`` has no C++ form in 3.2.1. Here a full
one (off-diagonal entries non-zero) is factored ``W = C^T C`` (``C = sqrt(Lambda) V^T`` from ``eigh``)
and charged as ``1/2 |C (u - u_ref)|^2`` (``ActivationModelQuad``) on a Python residual
(:class:`LinearControlResidual`, :class:`LinearStateResidual`): the same quadratic to rounding, but
its ``calc``/``calcDiff`` are Python callbacks at every node. A diagonal one uses the C++
``ResidualModelControl`` / ``ResidualModelState`` with ``ActivationModelWeightedQuad``.

Per update (the replay over ``updates``): the N+1 frame targets (rows ``(R row-major, p)``, one
``pin.SE3`` each), ``x_goal`` and ``u_ref`` (one shared residual each, set once) are set, ``problem.x0``
is the update's state, and ONE ``solve(..., maxiter=1)`` runs from the previous solution shifted by one
node (``xs = (x, xs[2:], xs[-1])``, ``us = (us[1:], us[-1])``, ``is_feasible=False``) with the
regularisation carried over (``init_reg = solver.preg``); ``ShootingProblem.nthreads = 1``
(``--nthreads``); the first update starts from ``us = u_ref`` and its rollout (feasible).
As crocoddyl_legged.py notes, BoxFDDP from an infeasible warm start computes unconstrained FDDP gains
and clamps the controls to the box in the forward pass. Times (``time.perf_counter``): ``update_ms``
from the references to the end of the solve, ``refs_ms`` the references alone, ``solve_ms`` the solve.
``--converge-every K``: every K updates a second solver (untimed) runs BoxFDDP to convergence on that
update's problem from the one-iteration solution, the reference optimum ``J*`` of the update.

Checks (``checks`` in the problem file): Crocoddyl's acceleration and Euler step at random states
against nvc_pin's (pin 4.1) and this venv's ``pin.aba`` (pin 4.0.0); Crocoddyl's ``J`` (and each
term) on nvc_pin's rollout of given controls (the cost alone) and on its own rollout (cost and
dynamics) against nvc_pin's. ``--tolerance`` (default 1e-10, relative on ``J``, absolute on ``a`` and
``x'``): a larger difference ends the script (exit 3) before any timing.

Usage: ``/work/venvs/croc/bin/python benchmarks/peers/crocoddyl_arm.py PROBLEM.json --out OUT.json``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import crocoddyl
import numpy as np
import pinocchio as pin
from peer_files import read_problem, versions  # benchmarks/peers/, the script's folder

#: keys the problem file must have
PROBLEM_KEYS = ("name", "urdf", "frame", "N", "dt", "Q", "P", "R_u", "frame_weight", "frame_terminal_weight",
                "wall", "u_min", "u_max", "updates")
#: the cost's term names, as nvc_pin's FramePoseCost.term_totals
TERMS = ("frame", "posture", "control", "limits")


def factor(W: np.ndarray) -> np.ndarray:
    """``C`` with ``C^T C = W`` for a symmetric positive semi-definite ``W`` (``sqrt(Lambda) V^T``).

    Raises:
        ValueError: ``W`` not symmetric, or with an eigenvalue below ``-1e-9 |W|``.
    """
    if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(W).max())):
        raise ValueError("weight matrix is not symmetric")
    lam, V = np.linalg.eigh(0.5 * (W + W.T))
    if lam.min() < -1e-9 * max(1.0, np.abs(lam).max()):
        raise ValueError(f"weight matrix is not positive semi-definite (eigenvalue {lam.min():.3g})")
    return np.sqrt(np.maximum(lam, 0.0))[:, None] * V.T


def is_diagonal(W: np.ndarray) -> bool:
    return not np.any(W - np.diag(np.diag(W)))


class LinearControlResidual(crocoddyl.ResidualModelAbstract):
    """``r = C (u - u_ref)`` (Python; ``C^T C = R_u``): a full control weight with ``ActivationModelQuad``."""

    def __init__(self, state, C: np.ndarray, u_ref: np.ndarray):
        crocoddyl.ResidualModelAbstract.__init__(self, state, C.shape[0], C.shape[1], False, False, True)
        self.C, self.reference = np.asarray(C, dtype=float), np.asarray(u_ref, dtype=float).copy()

    def calc(self, data, x, u=None):
        if u is None:
            data.r[:] = 0.0
        else:
            data.r[:] = self.C @ (u - self.reference)

    def calcDiff(self, data, x, u=None):
        if u is not None:
            data.Ru[:, :] = self.C


class LinearStateResidual(crocoddyl.ResidualModelAbstract):
    """``r = C (x - x_ref)`` (Python; a flat model, so ``x (-) x_ref = x - x_ref``; ``C^T C = P``)."""

    def __init__(self, state, C: np.ndarray, x_ref: np.ndarray, nu: int):
        crocoddyl.ResidualModelAbstract.__init__(self, state, C.shape[0], nu, True, True, False)
        self.C, self.reference = np.asarray(C, dtype=float), np.asarray(x_ref, dtype=float).copy()

    def calc(self, data, x, u=None):
        data.r[:] = self.C @ (x - self.reference)

    def calcDiff(self, data, x, u=None):
        data.Rx[:, :] = self.C


def se3(row) -> pin.SE3:
    """The ``pin.SE3`` of a target row ``(R row-major, p)`` (12,)."""
    row = np.asarray(row, dtype=float)
    return pin.SE3(row[:9].reshape(3, 3), row[9:])


class ArmPeer:
    """The Crocoddyl problem of a problem file (see the module), its BoxFDDP solver, one update at a time.

    Raises:
        ValueError: a frame the model lacks, a model that is not flat, a non-diagonal Q, sizes that differ
            from the problem file's.
    """

    def __init__(self, spec: dict, nthreads: int = 1):
        self.model = pin.buildModelFromUrdf(spec["urdf"])
        model = self.model
        if model.nq != model.nv:
            raise ValueError(f"{spec['urdf']}: nq {model.nq} != nv {model.nv}: the peer models flat arms only")
        if not model.existFrame(spec["frame"]):
            raise ValueError(f"{spec['urdf']}: no frame {spec['frame']!r}; frames: {[f.name for f in model.frames]}")
        self.fid = model.getFrameId(spec["frame"])
        self.N, self.dt = int(spec["N"]), float(spec["dt"])
        nx, nv = model.nq + model.nv, model.nv
        Q, P, R = (np.asarray(spec[k], dtype=float) for k in ("Q", "P", "R_u"))
        if Q.shape != (2 * nv, 2 * nv) or P.shape != (2 * nv, 2 * nv) or R.shape != (nv, nv):
            raise ValueError(f"Q {Q.shape}, P {P.shape}, R_u {R.shape}: expected ({2 * nv}, {2 * nv}) and ({nv}, {nv})")
        if not is_diagonal(Q):
            raise ValueError("Q has off-diagonal entries: the peer's running posture term is diagonal")
        self.full = {"R_u": not is_diagonal(R), "P": not is_diagonal(P)}
        self.state = crocoddyl.StateMultibody(model)
        self.actuation = crocoddyl.ActuationModelFull(self.state)
        nu = self.nu = self.actuation.nu
        x0 = np.zeros(nx)
        u0 = np.zeros(nu)
        state = self.state
        # shared references: one residual each for x_goal and u_ref (set once per update)
        self.posture = crocoddyl.ResidualModelState(state, x0.copy(), nu)
        posture_cost = crocoddyl.CostModelResidual(
            state, crocoddyl.ActivationModelWeightedQuad(np.diag(Q).copy()), self.posture)
        if self.full["R_u"]:
            self.control = LinearControlResidual(state, factor(R), u0)
            control_cost = crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelQuad(nu), self.control)
        else:
            self.control = crocoddyl.ResidualModelControl(state, u0.copy())
            control_cost = crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(np.diag(R).copy()), self.control)
        if self.full["P"]:
            self.terminal_posture = LinearStateResidual(state, factor(P), x0, nu)
            terminal_cost = crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelQuad(nx),
                                                        self.terminal_posture)
        else:
            self.terminal_posture = crocoddyl.ResidualModelState(state, x0.copy(), nu)
            terminal_cost = crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(np.diag(P).copy()), self.terminal_posture)
        wall_cost = self._wall_cost(spec["wall"])
        w, w_N = (np.asarray(spec[k], dtype=float) for k in ("frame_weight", "frame_terminal_weight"))
        self.frames = []
        running = []
        lo, hi = np.asarray(spec["u_min"], dtype=float), np.asarray(spec["u_max"], dtype=float)
        for _ in range(self.N):
            costs = crocoddyl.CostModelSum(state, nu)
            frame = crocoddyl.ResidualModelFramePlacement(state, self.fid, pin.SE3.Identity(), nu)
            self.frames.append(frame)
            costs.addCost("frame", crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(w.copy()), frame), 1.0)
            costs.addCost("posture", posture_cost, 1.0)
            costs.addCost("control", control_cost, 1.0)
            if wall_cost is not None:
                costs.addCost("limits", wall_cost, 1.0)
            dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, self.actuation, costs)
            iam = crocoddyl.IntegratedActionModelEuler(dam, self.dt)
            iam.u_lb, iam.u_ub = lo.copy(), hi.copy()
            running.append(iam)
        costs = crocoddyl.CostModelSum(state, nu)
        self.terminal_frame = None
        if np.any(w_N):
            self.terminal_frame = crocoddyl.ResidualModelFramePlacement(state, self.fid, pin.SE3.Identity(), nu)
            costs.addCost("frame", crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(w_N.copy()), self.terminal_frame), 1.0)
        costs.addCost("posture", terminal_cost, 1.0)
        if wall_cost is not None:  # nvc_pin charges dt W(x_N); the terminal model does not scale by dt
            costs.addCost("limits", wall_cost, self.dt)
        self.running = running
        self.terminal = crocoddyl.IntegratedActionModelEuler(
            crocoddyl.DifferentialActionModelFreeFwdDynamics(state, self.actuation, costs), 0.0)
        self.problem = crocoddyl.ShootingProblem(x0, running, self.terminal)
        if self.problem.nthreads != nthreads:  # the wheel's default is the machine's cores
            self.problem.nthreads = nthreads
        self.solver = crocoddyl.SolverBoxFDDP(self.problem)
        self.started = False

    def _wall_cost(self, wall: dict):
        """nvc_pin's limit wall as a weighted quadratic barrier on ``x - 0`` (``None`` without a wall)."""
        idx = np.asarray(wall["idx_q"], dtype=int)
        if idx.size == 0:
            return None
        nx = self.model.nq + self.model.nv
        big = 1e10  # unwalled coordinates: bounds far away and weight 0
        lb, ub, wt = np.full(nx, -big), np.full(nx, big), np.zeros(nx)
        lb[idx], ub[idx] = wall["lower"], wall["upper"]
        wt[idx] = np.sqrt(np.asarray(wall["weight"], dtype=float))  # the activation is 1/2 |wt * d|^2
        residual = crocoddyl.ResidualModelState(self.state, np.zeros(nx), self.nu)
        act = crocoddyl.ActivationModelWeightedQuadraticBarrier(crocoddyl.ActivationBounds(lb, ub, 1.0), wt)
        return crocoddyl.CostModelResidual(self.state, act, residual)

    def set_references(self, targets, x_goal: np.ndarray, u_ref: np.ndarray) -> None:
        """The frame targets (N+1, 12), the posture reference ``x_goal`` and the control reference ``u_ref``."""
        for frame, row in zip(self.frames, targets):
            frame.reference = se3(row)
        if self.terminal_frame is not None:
            self.terminal_frame.reference = se3(targets[self.N])
        self.posture.reference = x_goal
        self.terminal_posture.reference = x_goal
        self.control.reference = u_ref
        self.u_ref = u_ref

    def update(self, x: np.ndarray, targets, x_goal: np.ndarray, u_ref: np.ndarray) -> dict:
        """One control update from ``x`` (see the module). Returns times [s], the cost, the step, ``u0``."""
        t0 = time.perf_counter()
        self.set_references(targets, x_goal, u_ref)
        t1 = time.perf_counter()
        self.problem.x0 = x
        solver = self.solver
        if not self.started:
            us = [np.array(u_ref, dtype=float) for _ in range(self.N)]
            xs, feasible, reg = self.problem.rollout(us), True, solver.reg_min
            self.started = True
        else:
            us = [np.array(u) for u in solver.us[1:]] + [np.array(solver.us[-1])]
            xs = [x.copy()] + [np.array(s) for s in solver.xs[2:]] + [np.array(solver.xs[-1])]
            feasible, reg = False, solver.preg
        t2 = time.perf_counter()
        solver.solve(xs, us, 1, feasible, reg)
        t3 = time.perf_counter()
        return {"update_s": t3 - t0, "refs_s": t1 - t0, "solve_s": t3 - t2, "cost": float(solver.cost),
                "step": float(solver.stepLength), "u0": np.array(solver.us[0])}

    # ------------------------------------------------------------------ checks
    def check_dynamics(self, cases: list[dict]) -> dict:
        """Largest differences of Crocoddyl's acceleration and Euler step from nvc_pin's (``a``,
        ``x_next``) and of its acceleration from this venv's ``pin.aba``."""
        dam = self.running[0].differential
        dd, rd, data = dam.createData(), self.running[0].createData(), self.model.createData()
        nq = self.model.nq
        err = {"a_vs_nvc": 0.0, "x_next_vs_nvc": 0.0, "a_vs_pin_aba": 0.0, "cases": len(cases)}
        for c in cases:
            x, u = np.asarray(c["x"], dtype=float), np.asarray(c["u"], dtype=float)
            dam.calc(dd, x, u)
            self.running[0].calc(rd, x, u)
            err["a_vs_nvc"] = max(err["a_vs_nvc"], float(np.abs(dd.xout - c["a"]).max()))
            err["x_next_vs_nvc"] = max(err["x_next_vs_nvc"], float(np.abs(rd.xnext - c["x_next"]).max()))
            a_pin = pin.aba(self.model, data, x[:nq], x[nq:], u)
            err["a_vs_pin_aba"] = max(err["a_vs_pin_aba"], float(np.abs(dd.xout - a_pin).max()))
        return err

    def term_totals(self) -> dict:
        """Each term's part of ``J`` after ``problem.calc`` (the running models' times ``dt``)."""
        out = dict.fromkeys(TERMS, 0.0)
        for d in self.problem.runningDatas:
            for name, c in d.differential.costs.costs.todict().items():
                out[name] += self.dt * c.cost
        td = self.problem.terminalData.differential.costs.costs.todict()
        for name, c in td.items():
            out[name] += c.cost * (self.dt if name == "limits" else 1.0)
        return out

    def check_cost(self, case: dict) -> dict:
        """Crocoddyl's ``J`` (and its terms) of the controls ``U`` from ``x0`` on nvc_pin's rollout ``X``
        and on its own, beside nvc_pin's; the largest state difference of the two rollouts."""
        x0 = np.asarray(case["x0"], dtype=float)
        self.set_references(np.asarray(case["targets"], dtype=float), np.asarray(case["x_goal"], dtype=float),
                            np.asarray(case["u_ref"], dtype=float))
        self.problem.x0 = x0
        us = [np.asarray(u, dtype=float) for u in case["U"]]
        X_nvc = [np.asarray(s, dtype=float) for s in case["X"]]
        J_on_nvc = float(self.problem.calc(X_nvc, us))
        terms = self.term_totals()
        xs = self.problem.rollout(us)
        J_own = float(self.problem.calc(xs, us))
        J = float(case["J"])
        return {"name": case["name"], "J_nvc": J, "J_croc_on_nvc_rollout": J_on_nvc, "J_croc_own_rollout": J_own,
                "rel_diff_on_nvc_rollout": abs(J_on_nvc - J) / abs(J), "rel_diff_own_rollout": abs(J_own - J) / abs(J),
                "terms_croc": terms, "terms_nvc": case["terms"],
                "max_rollout_state_diff": float(np.abs(np.array(xs) - np.array(X_nvc)).max())}


def wall_excess(spec: dict, X: np.ndarray) -> float:
    """The largest distance [rad or m] of a walled coordinate of ``X`` (K, nx) past the wall (0 inside)."""
    w = spec["wall"]
    idx = np.asarray(w["idx_q"], dtype=int)
    if idx.size == 0:
        return 0.0
    q = X[:, idx]
    return float(np.maximum(np.maximum(np.asarray(w["lower"]) - q, q - np.asarray(w["upper"])), 0.0).max())


def converge(peer: ArmPeer, ref: ArmPeer, x, targets, x_goal, u_ref, maxiter: int) -> dict:
    """``ref``'s BoxFDDP run to convergence (at most ``maxiter`` iterations, not timed) on one update's
    problem, from ``peer``'s one-iteration solution: the reference optimum ``J*`` of that update."""
    ref.set_references(targets, x_goal, u_ref)
    ref.problem.x0 = x
    xs = [x.copy()] + [np.array(s) for s in peer.solver.xs[1:]]
    done = ref.solver.solve(xs, [np.array(u) for u in peer.solver.us], maxiter, False, 1e-9)
    return {"J_star": float(ref.solver.cost), "converged": bool(done), "iterations": int(ref.solver.iter)}


def replay(spec: dict, nthreads: int = 1, converge_every: int = 0, maxiter: int = 200) -> dict:
    """One update per state of ``spec["updates"]`` (see the module): per-update times [ms], the cost and
    accepted step, the first controls, and how far each update's plan went past the limit wall; every
    ``converge_every`` updates (0: never) the update's problem solved to convergence (:func:`converge`)."""
    peer = ArmPeer(spec, nthreads)
    ref = ArmPeer(spec, nthreads) if converge_every > 0 else None
    ups = spec["updates"]
    x, tg, xg, ur = (np.asarray(ups[k], dtype=float) for k in ("x", "targets", "x_goal", "u_ref"))
    rows, excess, optimum = [], [], []
    for i in range(len(x)):
        rows.append(peer.update(x[i], tg[i], xg[i], ur[i]))
        excess.append(wall_excess(spec, np.array(peer.solver.xs)))
        if ref is not None and i % converge_every == 0:
            optimum.append({"update": i, **converge(peer, ref, x[i], tg[i], xg[i], ur[i], maxiter)})
    lo, hi = np.asarray(spec["u_min"], dtype=float), np.asarray(spec["u_max"], dtype=float)
    u0 = np.array([r["u0"] for r in rows])
    bad = [i for i, r in enumerate(rows) if not (np.isfinite(r["cost"]) and np.isfinite(r["u0"]).all())]
    at_limit = np.any((u0 <= lo + 1e-9 * np.abs(lo)) | (u0 >= hi - 1e-9 * np.abs(hi)), axis=1)
    return {"solver": "BoxFDDP", "maxiter": 1, "warm_start": "shift", "python_residuals": peer.full,
            "first_nonfinite_update": bad[0] if bad else None,
            "update_ms": [1e3 * r["update_s"] for r in rows], "refs_ms": [1e3 * r["refs_s"] for r in rows],
            "solve_ms": [1e3 * r["solve_s"] for r in rows], "cost": [r["cost"] for r in rows],
            "step": [r["step"] for r in rows], "u0": u0.tolist(), "updates_at_torque_limit": int(at_limit.sum()),
            "plan_wall_excess_max": float(max(excess)), "optimum": optimum}


def run_checks(spec: dict, nthreads: int = 1) -> dict:
    """The checks of the module on a fresh :class:`ArmPeer`."""
    checks = spec.get("checks", {})
    peer = ArmPeer(spec, nthreads)
    return {"dynamics": peer.check_dynamics(checks.get("dynamics", [])),
            "cost": [peer.check_cost(c) for c in checks.get("cost", [])]}


def failed_checks(result: dict, tol: float) -> list[str]:
    """The checks above ``tol`` (see the module), in words."""
    d, bad = result["dynamics"], []
    for key in ("a_vs_nvc", "x_next_vs_nvc", "a_vs_pin_aba"):
        if not d[key] <= tol:
            bad.append(f"dynamics {key} = {d[key]:.3g}")
    for c in result["cost"]:
        if not c["rel_diff_on_nvc_rollout"] <= tol:
            bad.append(f"cost {c['name']!r}: relative difference {c['rel_diff_on_nvc_rollout']:.3g} on nvc_pin's rollout")
    if not d["cases"] or not result["cost"]:
        bad.append("no dynamics or cost cases in the problem file")
    return bad


def parse_args(argv=None) -> argparse.Namespace:
    """The peer's command line (see the module's usage)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("problem", help="the problem file (JSON) that benchmarks/bench_arm_tracking.py writes")
    ap.add_argument("--out", required=True, help="write the results (JSON) here")
    ap.add_argument("--tolerance", type=float, default=1e-10,
                    help="largest difference of the checks (relative on J, absolute on a and x'; default 1e-10)")
    ap.add_argument("--checks-only", action="store_true", help="run the checks, not the replay")
    ap.add_argument("--nthreads", type=int, default=1,
                    help="ShootingProblem.nthreads (default 1, the single-core comparison; the wheel's default is the "
                         "machine's cores, and setting it prints Crocoddyl's 'multithreading support is not enabled')")
    ap.add_argument("--converge-every", type=int, default=0,
                    help="every this many updates also solve the update's problem to convergence, untimed (0: never)")
    ap.add_argument("--maxiter", type=int, default=200, help="iterations of those converged solves (default 200)")
    args = ap.parse_args(argv)
    if args.nthreads < 1 or args.converge_every < 0 or args.maxiter < 1:
        ap.error("--nthreads and --maxiter must be >= 1, --converge-every >= 0")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    spec = read_problem(args.problem, PROBLEM_KEYS)
    result = {"name": spec["name"], "N": int(spec["N"]), "dt": float(spec["dt"]), "versions": versions(),
              "checks": run_checks(spec, args.nthreads), "runs": []}
    bad = failed_checks(result["checks"], args.tolerance)
    result["failed_checks"] = bad
    if not bad and not args.checks_only:
        result["runs"].append(replay(spec, args.nthreads, args.converge_every, args.maxiter))
    Path(args.out).write_text(json.dumps(result))
    if bad:
        print(f"{args.problem}: Crocoddyl's problem differs from nvc_pin's: {'; '.join(bad)}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
