"""Milliseconds per control update: nvc_pin's arm tool-tracking controller beside Crocoddyl's BoxFDDP.

The task: the Panda's tool (``panda_hand_tcp``) from the SRDF ``default`` posture along a horizontal
circle of radius ``--radius`` (default 0.05 m) and period ``--period`` (default 2 s) that starts at the
tool (centre = tool - (radius, 0, 0)), the tool's orientation held (``arm_task(robot,
CirclePath(...), frame, q0)``). NVC's controller (``task.controller()``, an ``ArmTaskNVC``; its
compiled update, ``controller.backend``) runs on the MuJoCo plant (``PlantSpec("mujoco")``) for
``--duration`` seconds with a zero-order hold between updates; its time per update is the whole
``controller(t, x)`` call (``simulate``'s ``compute_times``, ``time.perf_counter``), which includes
``follow(t)``: the N+1 frame targets, and the posture and control references (``x_goal``, ``u_ref``)
that the controller moves along the path. After each call the cost's targets, ``x_goal`` and
``u_ref`` are read back and written, with the measured states, the problem (URDF, frame, N, dt, Q,
P, R_u, the frame weights, the limit wall, the torque limits) and check cases, to a JSON file;
``benchmarks/peers/crocoddyl_arm.py`` in the Crocoddyl venv (``--crocoddyl-python``) builds the same
problem, checks its dynamics and cost against nvc_pin's (to ``--tolerance``, else it stops before
timing), and replays the updates with ONE BoxFDDP iteration each from the previous solution shifted by
one node, its time covering the references, the warm start and ``solve(..., maxiter=1)``.

Two costs (``--costs``):

* ``exact``: the task's own cost. Its ``R_u`` (nu x nu) and terminal ``P`` (2nv x 2nv) are full
  matrices, which Crocoddyl 3.2.1 cannot express in C++ (its activations have diagonal Hessians): the
  peer charges them through Python residuals ``C (u - u_ref)``, ``C (x - x_goal)`` with ``C^T C = W``,
  exact to rounding but a Python callback per node (see the peer's module);
* ``diagonal``: the same task with ``R_u`` and ``P`` replaced by their diagonals, on which NVC runs
  again (its own closed loop, its own states) and Crocoddyl is C++ throughout: one problem for both.

Prints a markdown table (cost, controller, nodes, dt, median and 90th-percentile ms per update, the
ratios Crocoddyl/NVC and NVC/Crocoddyl of the medians, the median ``J`` of the plan each update keeps:
NVC's ``last_info.J``, Crocoddyl's ``solver.cost``) and the checks; every ``--converge-every``
updates the peer also solves that update's problem to convergence (untimed), and both ``J`` are
given over that reference optimum ``J*``; ``--json`` writes everything. Run
from the repository root: ``python benchmarks/bench_arm_tracking.py [--duration 4] [--costs exact diagonal]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
from crocoddyl_venv import DEFAULT_CROC_PYTHON, run_peer_script, start_bench  # benchmarks/, the script's folder

from nvc_pin.model.robot import Robot
from nvc_pin.ocp.frame_cost import FramePoseCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import PlantSpec
from nvc_pin.systems.arm import ArmTask, CirclePath, ToolErrors, arm_task, tool_frame
from nvc_pin.systems.arm.kinematics import ready_posture

#: the peer script, beside this one
PEER = Path(__file__).resolve().parent / "peers" / "crocoddyl_arm.py"
#: the Crocoddyl venv's interpreter (benchmarks/crocoddyl_env.sh makes one)
#: the two costs of the module
COSTS = ("exact", "diagonal")


def stats_ms(values, scale: float = 1.0) -> dict:
    """Median and 90th percentile [ms] of per-update times given in units of ``1/scale`` ms."""
    t = np.asarray(values, dtype=float) * scale
    return {"median_ms": float(np.median(t)), "p90_ms": float(np.percentile(t, 90)), "updates": int(t.size)}


def circle_task(robot: Robot, radius: float, period: float) -> ArmTask:
    """The module's task: the tool along a horizontal circle that starts where the tool is."""
    frame = tool_frame(robot)
    q0 = ready_posture(robot, frame)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    tool = data.oMf[robot.model.getFrameId(frame)]
    centre = tool.translation - np.array([radius, 0.0, 0.0])
    return arm_task(robot, CirclePath(centre, radius, period, rotation=tool.rotation.copy()), frame, q0)


def diagonal_task(task: ArmTask) -> ArmTask:
    """``task`` with the cost's ``R_u`` and ``P`` replaced by their diagonals (the rest, the controller's
    settings included, unchanged)."""
    c, p = task.problem.cost_model, task.problem
    cost = FramePoseCost(p.robot, task.frame, task.target.pose_at(0.0), c.Q, frame_weight=c.frame_term.weight,
                         frame_terminal_weight=c.frame_term.terminal_weight, x_goal=c.x_goal,
                         P=np.diag(np.diag(c.P)), R_u=np.diag(np.diag(c.R_u)), u_ref=c.u_ref, wall=c.wall)
    cost.set_targets(task.target.poses(0.0, p.dt, p.N + 1), p.N + 1)
    return task._replace(problem=ControlProblem(p.robot, cost, p.horizon, p.dt, discretization=p.discretization))


def run_nvc(task: ArmTask, duration: float) -> dict:
    """NVC on the MuJoCo plant (zero-order hold) for ``duration`` [s]: per update the time ``t``, the
    state it updated from, the cost's references after the call, its compute time [s] and ``J``.

    Raises:
        RuntimeError: the controller's update is not the compiled one (the benchmark times that one).
    """
    ctl = task.controller()
    if ctl.backend != "compiled":
        raise RuntimeError(f"NVC's backend is {ctl.backend!r}, not 'compiled': build nvc_pin's compiled modules "
                           "(python -m nvc_pin.backends.native) before timing")
    spec = PlantSpec(kind="mujoco")
    plant = spec.build(task.problem.robot, task.problem.dt)
    cost = task.problem.cost_model
    rec = {"targets": [], "x_goal": [], "u_ref": [], "J": []}

    def record(i, t, x, u):
        rec["targets"].append(cost.frame_term.targets.copy())
        rec["x_goal"].append(cost.x_goal.copy())
        rec["u_ref"].append(np.zeros(task.problem.robot.nu) if cost.u_ref is None else cost.u_ref.copy())
        rec["J"].append(float(ctl.last_info.J))

    res = simulate(ctl, task.x_start, duration, plant=plant, callback=record, **spec.sim_options())
    K = len(rec["J"])
    errors = ToolErrors.of(task, res.times[: K + 1], res.states[: K + 1])
    return {"controller": ctl, "t": np.asarray(res.times[:K]), "x": np.asarray(res.states[:K]),
            "compute": np.asarray(res.compute_times[:K]), "status": str(res.status), "errors": errors,
            **{k: np.array(v) for k, v in rec.items()}}


def set_references(task: ArmTask, targets: np.ndarray, x_goal: np.ndarray, u_ref: np.ndarray) -> None:
    """The cost's references of one update (as the controller's ``follow`` left them)."""
    cost = task.problem.cost_model
    cost.frame_term.targets = np.ascontiguousarray(targets)
    cost.x_goal = np.array(x_goal)
    if cost.R_u is not None:
        cost.u_ref = np.array(u_ref)


def rollout(task: ArmTask, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """nvc_pin's Euler rollout of ``U`` (N, nu) from ``x0``."""
    disc = task.problem.discretization
    X = np.empty((U.shape[0] + 1, x0.size))
    X[0] = x0
    for k in range(U.shape[0]):
        X[k + 1] = disc.step(X[k], U[k])
    return X


def dynamics_cases(task: ArmTask, x0: np.ndarray, count: int = 8) -> list[dict]:
    """Random states near ``x0`` (fixed seed) with random torques inside the limits: nvc_pin's
    acceleration ``pin.aba`` (pin 4.1) and Euler step, for the peer to compare with."""
    robot, disc = task.problem.robot, task.problem.discretization
    model, data, nq = robot.model, robot.model.createData(), robot.nq
    rng = np.random.default_rng(0)
    cases = []
    for _ in range(count):
        q = pin.integrate(model, x0[:nq], 0.1 * rng.standard_normal(model.nv))
        x = np.concatenate([q, x0[nq:] + 0.5 * rng.standard_normal(model.nv)])
        u = rng.uniform(-0.5, 0.5, robot.nu) * robot.u_max
        a = pin.aba(model, data, q, x[nq:], robot.actuation @ u)
        cases.append({"x": x.tolist(), "u": u.tolist(), "a": a.tolist(), "x_next": disc.step(x, u).tolist()})
    return cases


def cost_case(task: ArmTask, name: str, x0: np.ndarray, U: np.ndarray, refs: tuple) -> dict:
    """nvc_pin's ``J`` and its terms of ``U`` from ``x0`` under one update's references ``refs``."""
    set_references(task, *refs)
    cost, dt = task.problem.cost_model, task.problem.dt
    X = rollout(task, x0, U)
    return {"name": name, "x0": x0.tolist(), "targets": refs[0].tolist(), "x_goal": refs[1].tolist(),
            "u_ref": refs[2].tolist(), "U": U.tolist(), "X": X.tolist(), "J": cost.total(X, U, dt),
            "terms": cost.term_totals(X, U, dt)}


def cost_cases(task: ArmTask, run: dict) -> list[dict]:
    """The cost check's cases: ``u_ref`` plus 2 % of the torque limit (seed 1) from the middle update;
    NVC's plan from the last update's state; and a state a joint past the limit wall (the wall term
    non-zero) with the mid-run controls."""
    robot, N = task.problem.robot, task.problem.N
    K = len(run["J"])
    refs = [(run["targets"][i], run["x_goal"][i], run["u_ref"][i]) for i in (K // 2, K - 1)]
    noise = 0.02 * robot.u_max * np.random.default_rng(1).standard_normal((N, robot.nu))
    U_mid = np.tile(refs[0][2], (N, 1)) + noise
    ctl = run["controller"]
    U_plan = ctl.feedback.rollout(run["x"][K - 1], ctl.plan)[1]
    wall = task.problem.cost_model.wall
    x_wall = run["x"][K // 2].copy()
    j = int(np.argmin(wall.upper - wall.lower))  # the narrowest walled joint (a finger): 3 mm past its upper wall
    x_wall[wall.idx_q[j]] = wall.upper[j] + 3e-3
    return [cost_case(task, "u_ref + 2 % noise, mid-run", run["x"][K // 2], U_mid, refs[0]),
            cost_case(task, "NVC's plan at the last update", run["x"][K - 1], U_plan, refs[1]),
            cost_case(task, "a finger 3 mm past the wall", x_wall, U_mid, refs[0])]


def wall_excess(task: ArmTask, X: np.ndarray) -> float:
    """The largest distance [rad or m] of a walled coordinate of ``X`` past the wall (0 inside)."""
    w = task.problem.cost_model.wall
    if w is None:
        return 0.0
    q = X[:, w.idx_q]
    return float(np.maximum(np.maximum(w.lower - q, q - w.upper), 0.0).max())


def problem_file(task: ArmTask, run: dict, name: str) -> dict:
    """The peer's problem (see the module): the task's problem, one record per update, the checks' cases."""
    p = task.problem
    cost, robot = p.cost_model, p.robot
    if np.any(robot.actuation != np.eye(robot.nv)):
        raise ValueError(f"{robot.name}: the peer's ActuationModelFull needs every joint actuated (B = I)")
    wall = cost.wall
    K = len(run["J"])
    checks = {"dynamics": dynamics_cases(task, run["x"][K // 2]), "cost": cost_cases(task, run)}
    return {
        "name": name, "robot": robot.name, "urdf": robot.urdf_path, "frame": task.frame, "N": p.N, "dt": p.dt,
        "Q": cost.Q.tolist(), "P": cost.P.tolist(),
        "R_u": (np.zeros((robot.nu, robot.nu)) if cost.R_u is None else cost.R_u).tolist(),
        "frame_weight": cost.frame_term.weight.tolist(), "frame_terminal_weight": cost.frame_term.terminal_weight.tolist(),
        "wall": {"idx_q": [] if wall is None else wall.idx_q.tolist(),
                 "lower": [] if wall is None else wall.lower.tolist(),
                 "upper": [] if wall is None else wall.upper.tolist(),
                 "weight": [] if wall is None else wall.weight.tolist()},
        "u_min": run["controller"].u_min.tolist(), "u_max": run["controller"].u_max.tolist(),
        "updates": {"t": run["t"].tolist(), "x": run["x"].tolist(), "targets": run["targets"].tolist(),
                    "x_goal": run["x_goal"].tolist(), "u_ref": run["u_ref"].tolist()},
        "checks": checks,
    }


def run_peer(python: str, problem_path: Path, out_path: Path, args: argparse.Namespace) -> dict:
    """Run the peer in its venv and read its results.

    Raises:
        RuntimeError: the peer failed, or its checks did (its stderr is in the message).
    """
    cmd = [python, str(PEER), str(problem_path), "--out", str(out_path), "--tolerance", repr(args.tolerance),
           "--nthreads", str(args.nthreads), "--converge-every", str(args.converge_every)]
    return run_peer_script(cmd, out_path)


def bench_cost(task: ArmTask, name: str, args: argparse.Namespace, python: str | None, workdir: Path) -> dict:
    """NVC's closed loop on ``task`` and, with ``python``, the peer's checks and replay of its updates."""
    run = run_nvc(task, args.duration)
    ctl = run["controller"]
    nvc = {"controller": f"NVC, {ctl.settings.iterations} iterations ({ctl.backend} update), MuJoCo loop "
                         f"({run['status']})", **stats_ms(run["compute"], 1e3), "median_J": float(np.median(run["J"]))}
    e = run["errors"]
    out = {"cost": name, "N": task.problem.N, "dt": task.problem.dt, "backend": ctl.backend, "nvc": nvc,
           "nvc_run": {"status": run["status"], "tool_rms_mm": 1e3 * e.rms_position(), "tool_max_mm": 1e3 * e.max_position(),
                       "tool_rms_mm_after_1s": 1e3 * e.rms_position(1.0), "state_wall_excess": wall_excess(task, run["x"])},
           "peer": None}
    if python is None:
        return out
    path = workdir / f"arm_{name}_problem.json"
    path.write_text(json.dumps(problem_file(task, run, name)))
    out["peer"] = run_peer(python, path, workdir / f"arm_{name}_crocoddyl.json", args)
    out["nvc_J"] = run["J"].tolist()
    return out


def table(results: list[dict]) -> str:
    """The markdown table of the module."""
    lines = ["| cost | controller | nodes | dt [s] | median ms/update | p90 ms | Crocoddyl/NVC | NVC/Crocoddyl | median J |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        base = r["nvc"]["median_ms"]
        lines.append(f"| {r['cost']} | {r['nvc']['controller']} | {r['N']} | {r['dt']:g} | {base:.2f} | "
                     f"{r['nvc']['p90_ms']:.2f} | 1 | 1 | {r['nvc']['median_J']:.5g} |")
        for run in (r["peer"] or {}).get("runs", []):
            s = stats_ms(run["update_ms"])
            py = [k for k, v in run["python_residuals"].items() if v]
            label = (f"Crocoddyl {run['solver']}, 1 iteration, shift warm start, replay of NVC's states"
                     + (f" (Python residual for the full {' and '.join(py)})" if py else " (C++ throughout)")
                     + ("" if run["first_nonfinite_update"] is None else f" (NaN from update {run['first_nonfinite_update']})"))
            lines.append(f"| {r['cost']} | {label} | {r['N']} | {r['dt']:g} | {s['median_ms']:.2f} | {s['p90_ms']:.2f} | "
                         f"{s['median_ms'] / base:.2f} | {base / s['median_ms']:.2f} | {np.median(run['cost']):.5g} |")
    return "\n".join(lines)


def report(r: dict) -> list[str]:
    """One cost's checks, NVC's tracking and the replay's details, a line each."""
    name, n = r["cost"], r["nvc_run"]
    out = [f"{name}: NVC on MuJoCo {n['status']}: tool error RMS {n['tool_rms_mm']:.2f} mm (after 1 s "
           f"{n['tool_rms_mm_after_1s']:.2f} mm, max {n['tool_max_mm']:.2f} mm); measured states past the limit "
           f"wall by at most {n['state_wall_excess']:.3g}"]
    peer = r["peer"]
    if peer is None:
        return out
    d = peer["checks"]["dynamics"]
    out.append(f"{name}: dynamics ({d['cases']} random states): max |a_croc - a_nvc| = {d['a_vs_nvc']:.2e}, "
               f"max |x'_croc - x'_nvc| = {d['x_next_vs_nvc']:.2e}, max |a_croc - aba_pin4.0| = {d['a_vs_pin_aba']:.2e}")
    for c in peer["checks"]["cost"]:
        terms = ", ".join(f"{k} {c['terms_nvc'][k]:.6g}/{c['terms_croc'][k]:.6g}" for k in c["terms_nvc"])
        out.append(f"{name}: cost of {c['name']}: J_nvc = {c['J_nvc']:.12g}, J_croc on NVC's rollout = "
                   f"{c['J_croc_on_nvc_rollout']:.12g} (rel {c['rel_diff_on_nvc_rollout']:.1e}), on its own = "
                   f"{c['J_croc_own_rollout']:.12g} (rel {c['rel_diff_own_rollout']:.1e}; rollouts differ by "
                   f"{c['max_rollout_state_diff']:.1e}); terms nvc/croc: {terms}")
    for run in peer["runs"]:
        if run["optimum"]:
            idx = [o["update"] for o in run["optimum"]]
            star = np.array([o["J_star"] for o in run["optimum"]])
            nvc, croc = np.asarray(r["nvc_J"])[idx] / star, np.asarray(run["cost"])[idx] / star
            conv = sum(o["converged"] for o in run["optimum"])
            out.append(f"{name}: against J* (BoxFDDP to convergence, untimed, at {len(idx)} updates, {conv} converged "
                       f"within its iteration cap): J/J* median NVC {np.median(nvc):.3g} (max {nvc.max():.3g}), "
                       f"Crocoddyl 1 iteration {np.median(croc):.3g} (max {croc.max():.3g}); J* median {np.median(star):.4g}")
        solve, refs = stats_ms(run["solve_ms"]), stats_ms(run["refs_ms"])
        out.append(f"{name}: Crocoddyl replay: solve() alone {solve['median_ms']:.2f} ms (p90 {solve['p90_ms']:.2f}), "
                   f"references {refs['median_ms']:.3f} ms; full steps {np.mean(np.asarray(run['step']) == 1.0):.0%}; "
                   f"a first control at the torque limit in {run['updates_at_torque_limit']} of {len(run['update_ms'])} "
                   f"updates; its plans past the limit wall by at most {run['plan_wall_excess_max']:.3g}")
    return out


def parse_args(argv=None) -> argparse.Namespace:
    """The command line (see the module)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=4.0, help="length of each closed loop [s] (default 4: two turns)")
    ap.add_argument("--radius", type=float, default=0.05, help="the circle's radius [m] (default 0.05)")
    ap.add_argument("--period", type=float, default=2.0, help="the circle's period [s] (default 2)")
    ap.add_argument("--costs", nargs="+", default=list(COSTS), choices=COSTS,
                    help="the task's cost, and/or its diagonalised R_u and P (default both)")
    ap.add_argument("--crocoddyl-python", help=f"the Crocoddyl venv's python (default {DEFAULT_CROC_PYTHON} "
                                               "if it exists, else the Crocoddyl rows are skipped)")
    ap.add_argument("--tolerance", type=float, default=1e-10,
                    help="the peer's checks: largest difference (relative on J, absolute on a and x'; default 1e-10)")
    ap.add_argument("--nthreads", type=int, default=1, help="Crocoddyl's ShootingProblem.nthreads (default 1)")
    ap.add_argument("--converge-every", type=int, default=40,
                    help="every this many updates the peer also solves the update's problem to convergence, untimed, "
                         "for a reference optimum J* (default 40; 0: never)")
    ap.add_argument("--workdir", help="where the problem and result files go (default a new temporary folder)")
    ap.add_argument("--json", help="write every result to this file")
    args = ap.parse_args(argv)
    if args.nthreads < 1 or args.converge_every < 0:
        ap.error("--nthreads must be >= 1 and --converge-every >= 0")
    for key in ("duration", "radius", "period", "tolerance"):
        if not getattr(args, key) > 0:
            ap.error(f"--{key} {getattr(args, key)}: must be > 0")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    python, workdir = start_bench("Panda tool tracking: ms per control update", "bench_arm_", args.crocoddyl_python, args.workdir)
    robot = Robot.from_example_robot_data("panda")
    task = circle_task(robot, args.radius, args.period)
    print(f"circle of radius {args.radius:g} m, period {args.period:g} s; {args.duration:g} s per run on MuJoCo "
          f"(zero-order hold)\n{task.describe()}")
    results = []
    for name in args.costs:
        results.append(bench_cost(task if name == "exact" else diagonal_task(task), name, args, python, workdir))
        print(f"{name}: done (NVC {results[-1]['nvc_run']['status']}, {results[-1]['backend']} update)", flush=True)
    print()
    print(table(results))
    print()
    for r in results:
        print("\n".join(report(r)))
    if results[0]["peer"] is not None:
        print(f"Crocoddyl versions: {results[0]['peer']['versions']}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=str))
        print("wrote", args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
