#!/usr/bin/env python3
"""Crocoddyl peer benchmark: one BoxFDDP iteration per control update on a quadruped's stand problem.

Runs inside the separate venv made by ``benchmarks/crocoddyl_env.sh`` (``crocoddyl==3.2.1`` beside
``pin==4.0.0``); it must not import ``nvc_pin`` or ``mujoco`` (nvc_pin needs pin 4.1, with which this
Crocoddyl wheel is binary-incompatible). ``benchmarks/bench_legged.py`` writes the problem file from
nvc_pin's own stand controller and runs this script on it; all units SI (m, rad, s, N, N m).

Problem (the stand problem of nvc_pin's ``make_legged_controller(legged, "stand")``):

* state ``x = (q, v)``, free-flyer base (``pin.buildModelFromUrdf(urdf, JointModelFreeFlyer())``),
  actuation ``ActuationModelFloatingBase`` (one torque per joint);
* dynamics: ``DifferentialActionModelContactFwdDynamics`` with one
  ``ContactModel3D(state, foot, anchor, LOCAL_WORLD_ALIGNED, nu, [kp, kd])`` per foot (Baumgarte
  ``J a + Jdot v = -kd J v - kp (p - anchor)``, the anchors those nvc_pin's controller sets at the
  update's state: the feet where they are, at the ground's height, ``ContactModes.anchor``), integrated by ``IntegratedActionModelEuler``:
  ``dx = (dt v + dt^2 a, dt a)``, ``x' = x (+) dx``, i.e. the semi-implicit ``v' = v + dt a``,
  ``q' = q (+) dt v'`` of nvc_pin's ``ScheduledContactEuler`` (crocoddyl 3.2.1
  ``core/integrator/euler.hxx``);
* cost ``J = sum_k dt (1/2 e_k^T Q e_k + 1/2 (u_k - u_ref)^T R (u_k - u_ref)) + 1/2 e_N^T P e_N``,
  ``e = x (-) x_ref``: a ``ResidualModelState(x_ref)`` with ``ActivationModelWeightedQuad(Q)`` and a
  ``ResidualModelControl(u_ref)`` with ``ActivationModelWeightedQuad(R)``, both of weight 1, in the
  running model, which ``IntegratedActionModelEuler(dam, dt)`` multiplies by ``dt``
  (``d->cost = time_step_ * d->differential->cost``); ``ActivationModelWeightedQuad(P)`` in the
  terminal model, whose ``calc(data, x)`` does not scale (``d->cost = d->differential->cost``).
  Q, P, R are diagonal in nvc_pin's legged cost; its friction-cone and swing terms are zero on a
  stand inside the cone and are not modelled here;
* torque box ``|u| <= torque_limit`` on the running model: ``SolverBoxFDDP``.

Per update (the replay over the states of ``updates``, or ``--serve``): the state reference and the
four anchors are set (one running model shared by all nodes, so once each), ``problem.x0`` is the
update's state, and ONE ``solve(..., maxiter=1)`` runs from the previous solution shifted by one
node, with the regularisation carried over (``init_reg = solver.preg``). Warm starts
(``--warm-starts``):

    shift    xs = (x, xs[2:], xs[-1]), us = (us[1:], us[-1]), ``is_feasible=False`` (the common MPC
             pattern). Crocoddyl 3.2.1's BoxFDDP then computes unconstrained FDDP gains (its box QP
             runs only on a feasible iterate: checked, its gains equal ``SolverFDDP``'s to 0.0 with
             the limits active) and clamps the controls in the forward pass.
    rollout  us shifted, xs = ``problem.rollout(us)`` from x, ``is_feasible=True``: the box QP runs;
             the rollout is part of the update's time. Measured (2026-12-24) with a push of 0.3 m g:
             the open-loop rollout of the shifted controls from the pushed state runs away (a stand
             under constant torques is unstable): the first pushed update's iterate costs 2428
             against 0.09 for ``shift``, the line search takes partial steps, and on solo12 the
             iterate is NaN from 13 updates later on (``first_nonfinite_update``; go1 survived);
             ``shift`` closes the gap at x through the feedback gains and took full steps throughout.

The first update starts from ``us = u_ref`` and its rollout (feasible). Times: ``update_ms`` from the
reference setting to the end of the solve (what nvc_pin's ``run_legged`` measures around its
controller call), ``solve_ms`` the ``solve`` call alone (``time.perf_counter``).

Checks (``checks`` in the problem file, results under ``checks`` in the output):

* dynamics: Crocoddyl's acceleration and step at random states against the numbers nvc_pin computed
  with pin 4.1 (``a``, ``x_next``), and against ``pin.constraintDynamics`` of this venv's pin 4.0.0
  with the same contacts (a wrong Crocoddyl/Pinocchio binary pairing shows here);
* cost: Crocoddyl's ``J`` on nvc_pin's own rollout ``X`` of the controls ``U`` (the cost alone), and on
  its own rollout of ``U`` (cost and dynamics), against nvc_pin's ``J``.

``--serve`` (no checks, no replay): read one JSON object a line from stdin (``{"x", "x_ref", "u_ref", "anchors"}``),
run one update, answer one line ``{"u0", "K0", "xs0", "xs1", "cost", "solve_ms", "update_ms"}``; the control
law is ``u = u0 - K0 (x (-) xbar)`` with ``xbar`` between ``xs0`` and ``xs1``. An empty line ends it.

Usage: ``/work/venvs/croc/bin/python benchmarks/peers/crocoddyl_legged.py PROBLEM.json --out OUT.json``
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

#: the warm starts of the module's notes
WARM_STARTS = ("shift", "rollout")
#: keys the problem file must have
PROBLEM_KEYS = ("robot", "urdf", "feet", "N", "dt", "kp", "kd", "Q", "P", "R", "u_ref", "torque_limit", "updates")
#: proximal settings of the reference contact solve (those of nvc_pin's ContactModes)
PROX = (1e-13, 1e-10, 20)


class StandPeer:
    """The Crocoddyl stand problem of a problem file, its BoxFDDP solver, and one update at a time.

    Args:
        spec: the problem file's contents (see the module).
        warm_start: ``"shift"`` or ``"rollout"``.
        nthreads: ``ShootingProblem.nthreads``.
    """

    def __init__(self, spec: dict, warm_start: str = "shift", nthreads: int = 1):
        self.model = pin.buildModelFromUrdf(spec["urdf"], pin.JointModelFreeFlyer())
        self.feet = [str(f) for f in spec["feet"]]
        missing = [f for f in self.feet if not self.model.existFrame(f)]
        if missing:
            raise ValueError(f"{spec['urdf']}: no frame {missing}; frames: {[f.name for f in self.model.frames]}")
        self.foot_ids = [self.model.getFrameId(f) for f in self.feet]
        self.N, self.dt = int(spec["N"]), float(spec["dt"])
        self.kp, self.kd = float(spec["kp"]), float(spec["kd"])
        self.u_ref = np.asarray(spec["u_ref"], dtype=float)
        self.warm_start = warm_start
        self.state = crocoddyl.StateMultibody(self.model)
        self.actuation = crocoddyl.ActuationModelFloatingBase(self.state)
        nu = self.actuation.nu
        x0 = np.concatenate([pin.neutral(self.model), np.zeros(self.model.nv)])
        self.contacts = crocoddyl.ContactModelMultiple(self.state, nu)
        for name, fid in zip(self.feet, self.foot_ids):
            self.contacts.addContact(name, crocoddyl.ContactModel3D(
                self.state, fid, np.zeros(3), pin.LOCAL_WORLD_ALIGNED, nu, np.array([self.kp, self.kd])))
        self.state_residuals = []
        running_costs = crocoddyl.CostModelSum(self.state, nu)
        self._add_state_cost(running_costs, x0, spec["Q"])
        self.control_residual = crocoddyl.ResidualModelControl(self.state, self.u_ref.copy())
        running_costs.addCost("control", crocoddyl.CostModelResidual(
            self.state, crocoddyl.ActivationModelWeightedQuad(np.asarray(spec["R"], dtype=float)),
            self.control_residual), 1.0)
        terminal_costs = crocoddyl.CostModelSum(self.state, nu)
        self._add_state_cost(terminal_costs, x0, spec["P"])
        self.dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
            self.state, self.actuation, self.contacts, running_costs)
        self.running = crocoddyl.IntegratedActionModelEuler(self.dam, self.dt)
        limit = np.asarray(spec["torque_limit"], dtype=float)
        self.running.u_lb, self.running.u_ub = -limit, limit
        dam_t = crocoddyl.DifferentialActionModelContactFwdDynamics(
            self.state, self.actuation, self.contacts, terminal_costs)
        self.terminal = crocoddyl.IntegratedActionModelEuler(dam_t, 0.0)
        self.problem = crocoddyl.ShootingProblem(x0, [self.running] * self.N, self.terminal)
        self.problem.nthreads = nthreads
        self.solver = crocoddyl.SolverBoxFDDP(self.problem)
        self.started = False

    def _add_state_cost(self, costs, x_ref: np.ndarray, weights) -> None:
        residual = crocoddyl.ResidualModelState(self.state, x_ref.copy(), self.actuation.nu)
        self.state_residuals.append(residual)
        costs.addCost("state", crocoddyl.CostModelResidual(
            self.state, crocoddyl.ActivationModelWeightedQuad(np.asarray(weights, dtype=float)), residual), 1.0)

    def set_references(self, x_ref: np.ndarray, u_ref: np.ndarray, anchors: np.ndarray) -> None:
        """The state and torque references of every node and the feet's Baumgarte anchors (nfeet, 3) [m]."""
        for residual in self.state_residuals:
            residual.reference = x_ref
        self.control_residual.reference = u_ref
        self.u_ref = np.asarray(u_ref, dtype=float).copy()
        self.set_anchors(anchors)

    def set_anchors(self, anchors: np.ndarray) -> None:
        """The feet's Baumgarte anchors (nfeet, 3) [m] (every node shares the contact models)."""
        for name, p in zip(self.feet, anchors):
            self.contacts.contacts[name].contact.reference = p

    def update(self, x: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray, anchors: np.ndarray) -> dict:
        """One control update from ``x``: references, warm start, one BoxFDDP iteration.

        Returns ``{"update_s", "solve_s", "cost", "step", "u0"}``."""
        t0 = time.perf_counter()
        self.set_references(x_ref, u_ref, anchors)
        self.problem.x0 = x
        solver = self.solver
        if not self.started:
            us = [self.u_ref.copy() for _ in range(self.N)]
            xs, feasible, reg = self.problem.rollout(us), True, solver.reg_min
            self.started = True
        else:
            us = [np.array(u) for u in solver.us[1:]] + [np.array(solver.us[-1])]
            reg = solver.preg
            if self.warm_start == "shift":
                xs = [x.copy()] + [np.array(s) for s in solver.xs[2:]] + [np.array(solver.xs[-1])]
                feasible = False
            else:
                xs, feasible = self.problem.rollout(us), True
        t1 = time.perf_counter()
        solver.solve(xs, us, 1, feasible, reg)
        t2 = time.perf_counter()
        return {"update_s": t2 - t0, "solve_s": t2 - t1, "cost": float(solver.cost),
                "step": float(solver.stepLength), "u0": np.array(solver.us[0])}

    # ------------------------------------------------------------------ checks
    def reference_acceleration(self, x: np.ndarray, u: np.ndarray, anchors: np.ndarray) -> np.ndarray:
        """``a`` of ``pin.constraintDynamics`` (this venv's Pinocchio) with the same point contacts."""
        model = self.model
        cmodels = pin.StdVec_RigidConstraintModel()
        for fid, p in zip(self.foot_ids, anchors):
            frame = model.frames[fid]
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, frame.parentJoint, frame.placement,
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(self.kp, self.kd))
            cm.joint2_placement = pin.SE3(np.eye(3), np.asarray(p, dtype=float))
            cmodels.append(cm)
        cdatas = pin.StdVec_RigidConstraintData()
        for cm in cmodels:
            cdatas.append(cm.createData())
        data = model.createData()
        pin.initConstraintDynamics(model, data, cmodels, cdatas)
        tau = np.concatenate([np.zeros(6), u])
        nq = model.nq
        return pin.constraintDynamics(model, data, x[:nq], x[nq:], tau, cmodels, cdatas,
                                      pin.ProximalSettings(*PROX)).copy()

    def check_dynamics(self, cases: list[dict]) -> dict:
        """Largest differences of Crocoddyl's acceleration and Euler step from nvc_pin's (``a``,
        ``x_next``) and of its acceleration from this venv's ``pin.constraintDynamics``."""
        dd, rd = self.dam.createData(), self.running.createData()
        err = {"a_vs_nvc": 0.0, "x_next_vs_nvc": 0.0, "a_vs_pin_constraintDynamics": 0.0, "cases": len(cases)}
        for c in cases:
            x, u, anchors = (np.asarray(c[k], dtype=float) for k in ("x", "u", "anchors"))
            self.set_anchors(anchors)
            self.dam.calc(dd, x, u)
            self.running.calc(rd, x, u)
            err["a_vs_nvc"] = max(err["a_vs_nvc"], float(np.abs(dd.xout - c["a"]).max()))
            err["x_next_vs_nvc"] = max(err["x_next_vs_nvc"], float(np.abs(rd.xnext - c["x_next"]).max()))
            a_pin = self.reference_acceleration(x, u, anchors)
            err["a_vs_pin_constraintDynamics"] = max(err["a_vs_pin_constraintDynamics"],
                                                     float(np.abs(dd.xout - a_pin).max()))
        return err

    def check_cost(self, case: dict) -> dict:
        """Crocoddyl's ``J`` of the controls ``U`` from ``x0`` on nvc_pin's rollout ``X`` and on its own,
        beside nvc_pin's ``J``; and the largest state difference of the two rollouts."""
        x0, x_ref, u_ref, anchors = (np.asarray(case[k], dtype=float) for k in ("x0", "x_ref", "u_ref", "anchors"))
        self.set_references(x_ref, u_ref, anchors)
        self.problem.x0 = x0
        us = [np.asarray(u, dtype=float) for u in case["U"]]
        X_nvc = [np.asarray(s, dtype=float) for s in case["X"]]
        J_on_nvc = float(self.problem.calc(X_nvc, us))
        xs = self.problem.rollout(us)
        J_own = float(self.problem.calc(xs, us))
        J = float(case["J"])
        return {"name": case["name"], "J_nvc": J, "J_croc_on_nvc_rollout": J_on_nvc, "J_croc_own_rollout": J_own,
                "rel_diff_on_nvc_rollout": abs(J_on_nvc - J) / abs(J), "rel_diff_own_rollout": abs(J_own - J) / abs(J),
                "max_rollout_state_diff": float(np.abs(np.array(xs) - np.array(X_nvc)).max())}


def replay(spec: dict, warm_start: str, nthreads: int) -> dict:
    """One update per state of ``spec["updates"]`` (see the module): per-update times [ms], the
    iteration's cost and accepted step, the first control."""
    peer = StandPeer(spec, warm_start, nthreads)
    ups = spec["updates"]
    rows = [peer.update(*(np.asarray(v, dtype=float) for v in (x, r, u, a)))
            for x, r, u, a in zip(ups["x"], ups["x_ref"], ups["u_ref"], ups["anchors"])]
    limit = np.asarray(spec["torque_limit"], dtype=float)
    u0 = np.array([r["u0"] for r in rows])
    bad = [i for i, r in enumerate(rows) if not (np.isfinite(r["cost"]) and np.isfinite(r["u0"]).all())]
    return {"warm_start": warm_start, "solver": "BoxFDDP", "maxiter": 1, "nthreads": peer.problem.nthreads,
            "first_nonfinite_update": bad[0] if bad else None,
            "update_ms": [1e3 * r["update_s"] for r in rows], "solve_ms": [1e3 * r["solve_s"] for r in rows],
            "cost": [r["cost"] for r in rows], "step": [r["step"] for r in rows], "u0": u0.tolist(),
            "updates_at_torque_limit": int(np.sum(np.any(np.abs(u0) >= limit * (1 - 1e-9), axis=1)))}


def serve(spec: dict, warm_start: str, nthreads: int, inp=sys.stdin, out=sys.stdout) -> None:
    """The closed-loop mode of the module's notes: a state a line in, the control law a line out."""
    peer = StandPeer(spec, warm_start, nthreads)
    print(json.dumps({"ready": True}), file=out, flush=True)
    for line in inp:
        if not line.strip():
            break
        msg = json.loads(line)
        r = peer.update(*(np.asarray(msg[k], dtype=float) for k in ("x", "x_ref", "u_ref", "anchors")))
        s = peer.solver
        print(json.dumps({"u0": r["u0"].tolist(), "K0": np.asarray(s.K[0]).tolist(),
                          "xs0": np.asarray(s.xs[0]).tolist(), "xs1": np.asarray(s.xs[1]).tolist(),
                          "cost": r["cost"], "solve_ms": 1e3 * r["solve_s"], "update_ms": 1e3 * r["update_s"]}),
              file=out, flush=True)


def parse_args(argv=None) -> argparse.Namespace:
    """The peer's command line (see the module's usage)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("problem", help="the problem file (JSON) that benchmarks/bench_legged.py writes")
    ap.add_argument("--out", help="write the results (JSON) here (replay mode)")
    ap.add_argument("--warm-starts", nargs="+", default=["shift"], choices=WARM_STARTS,
                    help="warm starts to replay (default shift; --serve uses the first)")
    ap.add_argument("--nthreads", type=int, default=1,
                    help="ShootingProblem.nthreads (default 1, the single-core comparison; setting it prints "
                         "Crocoddyl's misleading 'multithreading support is not enabled')")
    ap.add_argument("--serve", action="store_true", help="closed-loop mode: states on stdin, control laws on stdout")
    args = ap.parse_args(argv)
    if args.nthreads < 1:
        ap.error(f"--nthreads {args.nthreads}: must be >= 1")
    if not args.serve and not args.out:
        ap.error("--out is required unless --serve")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    spec = read_problem(args.problem, PROBLEM_KEYS)
    if args.serve:
        serve(spec, args.warm_starts[0], args.nthreads)
        return 0
    checks = spec.get("checks", {})
    peer = StandPeer(spec, WARM_STARTS[0], args.nthreads)
    result = {"robot": spec["robot"], "N": peer.N, "dt": peer.dt, "versions": versions(),
              "checks": {"dynamics": peer.check_dynamics(checks.get("dynamics", [])),
                         "cost": [peer.check_cost(c) for c in checks.get("cost", [])]},
              "runs": [replay(spec, w, args.nthreads) for w in args.warm_starts]}
    Path(args.out).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
