"""Milliseconds per control update: nvc_pin's legged stand controller beside Crocoddyl's BoxFDDP.

For each robot of ``--robots``: NVC's stand controller (``make_legged_controller(legged, "stand")``,
one NVC iteration per update) runs on the MuJoCo plant for ``--duration`` seconds with a push on the
base; its time per update is ``run_legged``'s ``compute`` (the whole controller call). The states it
updated from, with its problem (URDF, feet, N, dt, Baumgarte gains, the diagonals of Q, P, R,
the torque limits) and each update's references (the cost's ``X_ref[0]`` and ``U_ref[0]``, the
contacts' anchors, read from nvc_pin's controller), go to a JSON file; ``benchmarks/peers/crocoddyl_legged.py`` in the
Crocoddyl venv (``--crocoddyl-python``) builds the same problem and replays the updates with ONE
BoxFDDP iteration each from the previous solution shifted by a node (the MPC peers' pattern; see
that script for the warm starts and the problem). Crocoddyl's time per update covers the
references, the warm start and ``solve(..., maxiter=1)``.

Before timing, the peer checks its problem against nvc_pin's: Crocoddyl's acceleration and Euler step
at random states against nvc_pin's (pin 4.1) and its own venv's ``pin.constraintDynamics``
(pin 4.0.0), and its ``J`` of two control sequences against nvc_pin's (on nvc_pin's rollout: the cost
alone; on its own rollout: cost and dynamics). nvc_pin's legged cost also has friction-cone terms,
zero while the planned forces stay in the cone: the check compares Crocoddyl's ``J`` with nvc_pin's
cost without them (its force tolerance infinite) and prints the whole cost beside it.

``--closed-loop`` also runs Crocoddyl as the controller on the same MuJoCo plant, push and duration
(``--serve`` through a pipe: a state out, ``u0``, ``K0`` and its first two nodes back), with the
feedback law of ``run_legged`` between updates at the plant's step: ``u = clip(u0 - K0 (x (-) xbar))``.

Prints a markdown table (robot, controller, nodes, dt, median and 90th-percentile ms per update, the
ratio to NVC's median, and the median cost ``J`` of the plan each update keeps: NVC's
``last_info.J``, Crocoddyl's ``solver.cost``; the same problem from the same states, so a lower ``J``
is a better plan, up to NVC's cone terms, which Crocoddyl's ``J`` lacks) and the checks; ``--json``
writes everything. Run from the repository root:
``python benchmarks/bench_legged.py [--robots solo12 go1] [--duration 10] [--closed-loop]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from crocoddyl_venv import DEFAULT_CROC_PYTHON, run_peer_script, start_bench  # benchmarks/, the script's folder

from nvc_pin.sim.plants.mujoco_legged import MujocoLeggedPlant
from nvc_pin.systems.legged.controller import LeggedNVC, LeggedSettings, make_legged_controller
from nvc_pin.systems.legged.cost import LeggedCost
from nvc_pin.systems.legged.robots import LeggedRobot, load_legged, quadrupeds
from nvc_pin.systems.legged.run import LeggedRun, Push, fallen, run_legged

#: the peer script, beside this one
PEER = Path(__file__).resolve().parent / "peers" / "crocoddyl_legged.py"
#: the Crocoddyl venv's interpreter (benchmarks/crocoddyl_env.sh makes one)
#: control period of the plant and the controller [s]: the controller's default step
TS = LeggedSettings().dt


def rest_errors(legged: LeggedRobot, X: np.ndarray, feet: np.ndarray, window: float = 1.0) -> dict:
    """Over the last ``window`` seconds of a run with states ``X`` (K+1, nx) and feet (K+1, nfeet, 3):
    the largest base-height error [m] and tilt [deg] from the standing state, and the largest
    horizontal foot slide from the start [m]."""
    tail = slice(max(0, len(X) - 1 - int(round(window / TS))), None)
    qx, qy = X[tail, 4], X[tail, 5]  # the base's quaternion (x, y, z, w): its z axis has z = 1 - 2 (x^2 + y^2)
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (qx**2 + qy**2), -1.0, 1.0)))
    slide = np.linalg.norm(feet[:, :, :2] - feet[0, :, :2], axis=2)
    return {"height": float(np.abs(X[tail, 2] - legged.x_stand[2]).max()), "tilt": float(tilt.max()),
            "slide": float(slide.max())}


def stats_ms(seconds_or_ms, scale: float = 1.0) -> dict:
    """Median and 90th percentile [ms] of per-update times given in units of ``1/scale`` ms."""
    t = np.asarray(seconds_or_ms, dtype=float) * scale
    return {"median_ms": float(np.median(t)), "p90_ms": float(np.percentile(t, 90)), "updates": int(t.size)}


def references(legged: LeggedRobot, controller: LeggedNVC, x: np.ndarray, t: float = 0.0):
    """``(x_ref, u_ref, anchors)`` of an update from ``x`` at ``t``, as nvc_pin's controller sets them:
    the cost's state and torque references (the same at every knot of a stand: the standing posture
    on the feet where they are, its gravity compensation) and the contacts' Baumgarte anchors
    (nfeet, 3) [m] (the feet where they are, at the ground's height).

    Raises:
        ValueError: references that change along the horizon (not a stand).
    """
    problem = controller.problem
    cost, disc = problem.cost_model, problem.discretization
    disc.start(t, x)
    cost.start(x)
    if not (np.all(cost.X_ref == cost.X_ref[0]) and np.all(cost.U_ref == cost.U_ref[0])):
        raise ValueError("the cost's references change along the horizon: the peer models a stand only")
    return cost.X_ref[0].copy(), cost.U_ref[0].copy(), disc.modes.anchors.copy()


def dynamics_cases(legged: LeggedRobot, controller: LeggedNVC, x0: np.ndarray, count: int = 5) -> list[dict]:
    """Random states near ``x0`` (fixed seed) with random torques, the feet anchored at ``x0``: nvc_pin's
    acceleration ``a`` and Euler step ``x_next`` for the peer to compare with."""
    disc = controller.problem.discretization
    model, nq, nu = legged.robot.model, legged.robot.nq, legged.robot.nu
    rng = np.random.default_rng(0)
    disc.start(0.0, x0)
    anchors = disc.modes.anchors.copy()
    cases = []
    for _ in range(count):
        disc.start(0.0, x0)
        q = pin.integrate(model, x0[:nq], 0.05 * rng.standard_normal(model.nv))
        x = np.concatenate([q, x0[nq:] + 0.5 * rng.standard_normal(model.nv)])
        u = rng.uniform(-0.5, 0.5, nu) * legged.torque_limit
        a = disc.modes.acceleration(q, x[nq:], disc.B @ u, (True,) * len(legged.feet))
        cases.append({"x": x.tolist(), "u": u.tolist(), "anchors": anchors.tolist(), "a": a.tolist(),
                      "x_next": disc.step_at(0, x, u).tolist()})
    return cases


def cost_cases(legged: LeggedRobot, controller: LeggedNVC,
               cases: list[tuple[str, np.ndarray, np.ndarray]]) -> list[dict]:
    """nvc_pin's ``J`` of the controls ``U`` (N, nu) from ``x0`` for each ``(name, x0, U)`` of ``cases``,
    with the rollout ``X``: the cost without its friction-cone terms (force tolerance infinite, so
    ``w_f = 0``; the part Crocoddyl models) and the whole cost (the same where the planned forces stay
    in the cone)."""
    problem = controller.problem
    cost, disc = problem.cost_model, problem.discretization
    quadratic = LeggedCost(legged, disc, replace(cost.weights, force=np.inf))
    out = []
    for name, x0, U in cases:
        x_ref, u_ref, anchors = references(legged, controller, x0)
        disc.start(0.0, x0)
        quadratic.start(x0)
        X = disc.rollout(x0, U).copy()
        out.append({"name": name, "x0": x0.tolist(), "x_ref": x_ref.tolist(), "u_ref": u_ref.tolist(),
                    "anchors": anchors.tolist(),
                    "U": U.tolist(), "X": X.tolist(), "J": quadratic.total(X, U, problem.dt),
                    "J_with_cone_terms": cost.total(X, U, problem.dt)})
    return out


def check_controls(legged: LeggedRobot, controller: LeggedNVC, run: LeggedRun,
                   push: Push) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The cost check's two control sequences: ``u_ref`` plus 2 % of the torque limit in random
    directions (fixed seed) from the state 0.5 s before the push, and the controls NVC's feedback
    rollout applies along its plan after one more update from the state at the push's end."""
    problem = controller.problem
    N, K = problem.N, len(run.compute)
    at = [run.X[min(K - 1, int(round(t / problem.dt)))] for t in (push.time - 0.5, push.time + push.duration)]
    noise = 0.02 * legged.torque_limit * np.random.default_rng(1).standard_normal((N, legged.robot.nu))
    controller(push.time + push.duration, at[1])
    U_plan = controller.feedback.rollout(at[1], controller.plan)[1]
    return [("u_ref + 2 % noise, 0.5 s before the push", at[0], np.tile(problem.cost_model.u_ref, (N, 1)) + noise),
            ("NVC's closed-loop plan at the push's end", at[1], U_plan)]


def problem_file(legged: LeggedRobot, controller: LeggedNVC, run: LeggedRun, push: Push) -> dict:
    """The peer's problem (see the module): nvc_pin's stand problem, one record per update of ``run``
    and the checks' cases (:func:`dynamics_cases` around the run's middle state, :func:`check_controls`)."""
    problem = controller.problem
    cost, modes = problem.cost_model, problem.discretization.modes
    K = len(run.compute)
    refs = [references(legged, controller, run.X[i], run.t[i]) for i in range(K)]
    return {
        "robot": legged.name, "urdf": legged.robot.urdf_path, "feet": list(legged.feet),
        "N": problem.N, "dt": problem.dt, "kp": modes.kp, "kd": modes.kd,
        "Q": np.diag(cost.Q).tolist(), "P": np.diag(cost.P).tolist(), "R": np.diag(cost.R_u).tolist(),
        "u_ref": cost.u_ref.tolist(), "torque_limit": legged.torque_limit.tolist(),
        "updates": {"x": run.X[:K].tolist(), "x_ref": [r[0].tolist() for r in refs],
                    "u_ref": [r[1].tolist() for r in refs], "anchors": [r[2].tolist() for r in refs]},
        "checks": {"dynamics": dynamics_cases(legged, controller, run.X[K // 2]),
                   "cost": cost_cases(legged, controller, check_controls(legged, controller, run, push))},
    }


def run_peer(python: str, problem_path: Path, out_path: Path, warm_starts: list[str], nthreads: int) -> dict:
    """Run the peer's replay in its venv and read its results.

    Raises:
        RuntimeError: the peer failed (its stderr is in the message).
    """
    cmd = [python, str(PEER), str(problem_path), "--out", str(out_path), "--nthreads", str(nthreads),
           "--warm-starts", *warm_starts]
    return run_peer_script(cmd, out_path)


def crocoddyl_closed_loop(legged: LeggedRobot, controller: LeggedNVC, plant: MujocoLeggedPlant, python: str,
                          problem_path: Path, args: argparse.Namespace, push: Push) -> dict:
    """Crocoddyl's BoxFDDP (one iteration per update, the first of ``--warm-starts``) as the controller
    of ``plant`` for ``--duration`` seconds with ``push``: its status, rest errors and times [ms]
    (the peer's own ``update_ms``; the pipe's round trip beside it)."""
    model, nq = legged.robot.model, legged.robot.nq
    lo, hi = -legged.torque_limit, legged.torque_limit
    cmd = [python, str(PEER), str(problem_path), "--serve", "--nthreads", str(args.nthreads),
           "--warm-starts", args.warm_starts[0]]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        if not json.loads(proc.stdout.readline()).get("ready"):
            raise RuntimeError(f"{' '.join(cmd)}: no ready line")
        K = int(round(args.duration / TS))
        x = legged.x_stand.copy()
        plant.reset(x)
        X, feet, update_ms, round_ms, costs = [x], [plant.foot_positions()], [], [], []
        status = "ok"
        for i in range(K):
            t = i * TS
            x_ref, u_ref, anchors = references(legged, controller, x)
            t0 = time.perf_counter()
            proc.stdin.write(json.dumps({"x": x.tolist(), "x_ref": x_ref.tolist(), "u_ref": u_ref.tolist(),
                                         "anchors": anchors.tolist()}) + "\n")
            proc.stdin.flush()
            msg = json.loads(proc.stdout.readline())
            round_ms.append(1e3 * (time.perf_counter() - t0))
            update_ms.append(msg["update_ms"])
            costs.append(msg["cost"])
            plant.set_base_force(np.asarray(push.force) if push.active(t) else None)
            x = plant.step_with(_crocoddyl_law(model, nq, plant.nstep, msg, lo, hi))
            X.append(x)
            feet.append(plant.foot_positions())
            if fallen(legged, x, plant):
                status = "fell"
                break
        proc.stdin.write("\n")
        proc.stdin.flush()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return {"status": status, "fell_at": TS * len(update_ms) if status == "fell" else None,
            "rest_errors": rest_errors(legged, np.array(X), np.array(feet)), "update": stats_ms(update_ms),
            "round_trip": stats_ms(round_ms), "median_J": float(np.median(costs))}


def _crocoddyl_law(model: pin.Model, nq: int, nstep: int, msg: dict, lo: np.ndarray, hi: np.ndarray):
    """``u(i, x) = clip(u0 - K0 (x (-) xbar(i / nstep)))``, ``xbar`` between Crocoddyl's first two nodes."""
    u0, K0 = np.asarray(msg["u0"]), np.asarray(msg["K0"])
    xs0, xs1 = np.asarray(msg["xs0"]), np.asarray(msg["xs1"])
    bars = [np.concatenate([pin.interpolate(model, xs0[:nq], xs1[:nq], i / nstep),
                            xs0[nq:] + (i / nstep) * (xs1[nq:] - xs0[nq:])]) for i in range(nstep)]

    def law(i: int, x: np.ndarray) -> np.ndarray:
        dx = np.concatenate([pin.difference(model, bars[i][:nq], x[:nq]), x[nq:] - bars[i][nq:]])
        return np.clip(u0 - K0 @ dx, lo, hi)

    return law


def bench_robot(name: str, args: argparse.Namespace, python: str | None, workdir: Path) -> dict:
    """NVC's run (the robot standing on the plant's foot spheres), the peer's replay (and closed loop)
    for one robot: rows of the table and the checks."""
    base = load_legged(name)
    plant = MujocoLeggedPlant(base.robot.urdf_path, base.robot, base.feet, TS)
    legged = base.with_foot_height(plant.foot_radius)
    controller = make_legged_controller(legged, "stand")
    problem = controller.problem
    push = Push(args.push_time, (args.push_force * legged.weight, 0.0, 0.0), args.push_duration)
    J: list[float] = []
    run = run_legged(legged, controller, plant, args.duration, pushes=[push],
                     callback=lambda i, t, x: J.append(controller.last_info.J))
    loops = "compiled" if type(problem.discretization).__name__ == "CompiledContactEuler" else "Python"
    nvc = {"controller": f"NVC, {controller.settings.iterations} iteration ({controller.backend} update, "
                         f"{loops} legged loops)",
           **stats_ms(run.compute, 1e3), "median_J": float(np.median(J))}
    out = {"robot": name, "N": problem.N, "dt": problem.dt, "nvc": nvc, "nvc_run": {
        "status": run.status, "fell_at": run.fell_at, "rest_errors": rest_errors(legged, run.X, run.feet)},
        "peer": None}
    if python is None:
        return out
    path = workdir / f"legged_{name}_problem.json"
    spec = problem_file(legged, controller, run, push)
    path.write_text(json.dumps(spec))
    out["peer"] = run_peer(python, path, workdir / f"legged_{name}_crocoddyl.json", args.warm_starts, args.nthreads)
    out["J_with_cone_terms"] = [c["J_with_cone_terms"] for c in spec["checks"]["cost"]]
    if args.closed_loop:
        out["closed_loop"] = crocoddyl_closed_loop(legged, controller, plant, python, path, args, push)
    return out


def table(results: list[dict]) -> str:
    """The markdown table of the module."""
    lines = ["| robot | controller | nodes | dt [s] | median ms/update | p90 ms | ratio to NVC | median J |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        base = r["nvc"]["median_ms"]
        rows = [(r["nvc"]["controller"] + f", MuJoCo loop ({r['nvc_run']['status']})", r["nvc"],
                 r["nvc"]["median_J"])]
        for run in (r["peer"] or {}).get("runs", []):
            bad = run["first_nonfinite_update"]
            rows.append((f"Crocoddyl {run['solver']}, 1 iteration, {run['warm_start']} warm start, replay"
                         + ("" if bad is None else f" (NaN from update {bad} on)"),
                         stats_ms(run["update_ms"]), float(np.median(run["cost"]))))
        if "closed_loop" in r:
            cl = r["closed_loop"]
            rows.append((f"Crocoddyl BoxFDDP, 1 iteration, {r['peer']['runs'][0]['warm_start']} warm start, MuJoCo "
                         f"loop ({cl['status']})", cl["update"], cl["median_J"]))
        for label, s, J in rows:
            lines.append(f"| {r['robot']} | {label} | {r['N']} | {r['dt']:g} | {s['median_ms']:.2f} | "
                         f"{s['p90_ms']:.2f} | {s['median_ms'] / base:.3f} | {J:.4g} |")
    return "\n".join(lines)


def report(r: dict) -> list[str]:
    """One robot's checks (when the peer ran) and closed-loop outcomes, a line each."""
    out, name = [], r["robot"]
    if r["peer"] is not None:
        d = r["peer"]["checks"]["dynamics"]
        out.append(f"{name}: dynamics ({d['cases']} random states): max |a_croc - a_nvc| = {d['a_vs_nvc']:.2e}, "
                   f"max |x'_croc - x'_nvc| = {d['x_next_vs_nvc']:.2e}, max |a_croc - a_pin4.0| = "
                   f"{d['a_vs_pin_constraintDynamics']:.2e}")
        for c, J_cone in zip(r["peer"]["checks"]["cost"], r["J_with_cone_terms"]):
            out.append(f"{name}: cost of {c['name']}: J_nvc = {c['J_nvc']:.12g} (with its cone terms {J_cone:.12g}), "
                       f"J_croc on NVC's rollout = {c['J_croc_on_nvc_rollout']:.12g} (rel "
                       f"{c['rel_diff_on_nvc_rollout']:.1e}), on its own = {c['J_croc_own_rollout']:.12g} (rel "
                       f"{c['rel_diff_own_rollout']:.1e}; the rollouts differ by {c['max_rollout_state_diff']:.1e})")
        for run in r["peer"]["runs"]:
            solve = stats_ms(run["solve_ms"])
            out.append(f"{name}: Crocoddyl replay, {run['warm_start']} warm start: solve() alone "
                       f"{solve['median_ms']:.2f} ms (p90 {solve['p90_ms']:.2f}), full steps "
                       f"{np.mean(np.asarray(run['step']) == 1.0):.0%}, first control at the torque limit in "
                       f"{run['updates_at_torque_limit']} of {len(run['update_ms'])} updates")
    for label, loop in (("NVC", r["nvc_run"]), ("Crocoddyl", r.get("closed_loop"))):
        if loop is not None:
            e = loop["rest_errors"]
            pipe = f"; pipe round trip {loop['round_trip']['median_ms']:.2f} ms" if "round_trip" in loop else ""
            out.append(f"{name}: {label} on MuJoCo: {loop['status']}; over the last second base height "
                       f"{1e3 * e['height']:.2f} mm and tilt {e['tilt']:.3f} deg off the stand, feet slid "
                       f"{1e3 * e['slide']:.2f} mm{pipe}")
    return out


def parse_args(argv=None) -> argparse.Namespace:
    """The command line (see the module)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", nargs="+", default=["solo12", "go1"], choices=quadrupeds(),
                    help="quadrupeds to run (default solo12 go1)")
    ap.add_argument("--duration", type=float, default=10.0, help="length of each closed loop [s] (default 10)")
    ap.add_argument("--push-time", type=float, default=2.0, help="start of the push on the base [s] (default 2)")
    ap.add_argument("--push-force", type=float, default=0.3,
                    help="push along world x, as a multiple of the robot's weight (default 0.3)")
    ap.add_argument("--push-duration", type=float, default=0.1, help="length of the push [s] (default 0.1)")
    ap.add_argument("--crocoddyl-python", help=f"the Crocoddyl venv's python (default {DEFAULT_CROC_PYTHON} "
                                               "if it exists, else the Crocoddyl rows are skipped)")
    ap.add_argument("--warm-starts", nargs="+", default=["shift"], choices=["shift", "rollout"],
                    help="Crocoddyl's warm starts (see benchmarks/peers/crocoddyl_legged.py; default shift, the "
                         "MPC peers' pattern; rollout diverges after a push; --closed-loop uses the first)")
    ap.add_argument("--nthreads", type=int, default=1, help="Crocoddyl's ShootingProblem.nthreads (default 1)")
    ap.add_argument("--closed-loop", action="store_true",
                    help="also run Crocoddyl as the controller on the MuJoCo plant (through a pipe)")
    ap.add_argument("--workdir", help="where the problem and result files go (default a new temporary folder)")
    ap.add_argument("--json", help="write every result to this file")
    args = ap.parse_args(argv)
    if not args.duration > args.push_time + args.push_duration:
        ap.error(f"--duration {args.duration}: must exceed the push's end ({args.push_time + args.push_duration} s)")
    if args.nthreads < 1:
        ap.error(f"--nthreads {args.nthreads}: must be >= 1")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    python, workdir = start_bench("Legged stand: ms per control update", "bench_legged_", args.crocoddyl_python, args.workdir)
    print(f"push {args.push_force:g} x weight along x at {args.push_time:g} s for {args.push_duration:g} s; "
          f"{args.duration:g} s per run")
    results = []
    for name in args.robots:
        results.append(bench_robot(name, args, python, workdir))
        print(f"{name}: done (NVC {results[-1]['nvc_run']['status']})", flush=True)
    print()
    print(table(results))
    print()
    for r in results:
        print("\n".join(report(r)))
    if results[0]["peer"] is not None:
        print(f"Crocoddyl versions: {results[0]['peer']['versions']}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
        print("wrote", args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
