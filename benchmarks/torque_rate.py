"""What the controller's law between updates buys against the zero-order hold (``simulate(torque_rate=...)``).

Each row is one setting run twice per start: the zero-order hold (``hold``: the control held over the
whole period, today's default) and the feedback rollout's law at 1 kHz (``1 kHz``:
``u = clip(v + K (x (-) xbar(s)))`` at every millisecond, :mod:`nvc_pin.control.torque_law`), on the
*same* plant (the same substeps or MuJoCo steps). Columns: the runs that reached the goal, and the
medians over the starts of the time to the goal [s], the final error and the run's cost
``sum_k ts l(x_k, u_k)`` (the controller's own cost model along the run, terminal term included).

* ``cartpole``: the swing-up and inversion (:func:`nvc_pin.systems.cartpole.cartpole_nvc`, its
  defaults: feedback rollout, T = 1 s) on Pinocchio's model by RK4 (``ts * 1 kHz`` substeps per period)
  with the pole's mass x1.2 (``--plant-mass-scale pole=1.2``), at control periods of 5, 10 and 20 ms;
  starts ``theta0 = pi + d``, ``d`` in :data:`CARTPOLE_STARTS`. "Reached": inverted and held
  (:func:`~nvc_pin.systems.cartpole.inversion_outcome`); the final error is ``|x_N (-) x_goal|``.
  A pushed row: period 10 ms and a kick of the pole's rate by :data:`KICK` rad/s at 5 s; a delayed
  row: an actuation delay of one period (the law then reads the plan one period on).
* ``panda``: a reach of every joint 0.4 rad (:func:`nvc_pin.systems.reach.run_reach`, the defaults chosen
  from the model, 5 ms) on MuJoCo (1 ms RK4), then with the control period forced to 10 ms, then that with
  the hand's mass x3, and 5 ms with a delay of one period; goals :data:`PANDA_OFFSETS` rad from the start. "Reached": every joint within 0.02 rad
  and 0.1 rad/s to the end; the final error is the largest joint error [rad].

Run: ``python benchmarks/torque_rate.py [--cases cartpole,panda] [--quick]`` (``--quick``: one start per
row). Prints one line per row; ``--json F`` writes them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nvc_pin import Robot  # noqa: E402
from nvc_pin.sim.closed_loop import simulate  # noqa: E402
from nvc_pin.sim.plants import PlantSpec  # noqa: E402
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state, inversion_outcome  # noqa: E402
from nvc_pin.systems.reach import offset_goal, run_reach, start_posture  # noqa: E402

RATE = 1000.0
#: the cart-pole's starts: theta0 = pi + d [rad]
CARTPOLE_STARTS = (0.0, 0.01, -0.01, 0.02, -0.02)
#: the pushed cart-pole row's kick of the pole's rate [rad/s] at 5 s
KICK = 3.0
#: the Panda's goals: every joint this far from the start [rad]
PANDA_OFFSETS = (0.4, 0.3, 0.5)


def _run_cost(ctl, res) -> float:
    return float(ctl.problem.cost_model.total(res.states, res.controls, ctl.dt)) if np.isfinite(res.states).all() \
        else float("inf")


def cartpole_rows(quick: bool) -> list[dict]:
    starts = CARTPOLE_STARTS[:1] if quick else CARTPOLE_STARTS
    settings = [("5 ms, pole x1.2", 0.005, None, 0), ("10 ms, pole x1.2", 0.010, None, 0),
                ("20 ms, pole x1.2", 0.020, None, 0), ("10 ms, pole x1.2, kick", 0.010, KICK, 0),
                ("10 ms, pole x1.2, delay 1", 0.010, None, 1)]
    rows = []
    for label, ts, kick, delay in settings:
        substeps = int(round(ts * RATE))
        for rate in (None, RATE):
            outs = []
            for d in starts:
                p = CartPoleParams(ts=ts)
                ctl = cartpole_nvc(p)
                robot = ctl.problem.robot
                spec = PlantSpec(substeps=substeps, scale_mass={"pole": 1.2}, torque_rate=rate, delay=delay)
                nq = robot.nq

                def push(t, x, kick=kick, ts=ts, nq=nq):
                    if kick is None or abs(t - 5.0) > 0.5 * ts:
                        return x
                    y = x.copy()
                    y[nq + 1] += kick
                    return y

                res = simulate(ctl, initial_state(robot, np.pi + d), 8.0, plant=spec.build(robot, ctl.dt),
                               disturbance=push, **spec.sim_options())
                o = inversion_outcome(res)
                x_goal = ctl.problem.cost_model.x_goal
                err = float(np.linalg.norm(ctl.problem.cost_model.manifold.difference(x_goal, res.states[-1]))) \
                    if np.isfinite(res.states[-1]).all() else float("inf")
                outs.append({"reached": bool(o["success"]), "time": o["converged_at"], "error": err,
                             "cost": _run_cost(ctl, res), "ms": res.compute_ms()["median"]})
            rows.append(_row("cartpole", label, rate, substeps, outs))
    return rows


def panda_rows(quick: bool) -> list[dict]:
    robot = Robot.from_example_robot_data("panda", load_visuals=False)
    q0 = start_posture(robot)
    offsets = PANDA_OFFSETS[:1] if quick else PANDA_OFFSETS
    settings = [("MuJoCo, 5 ms", None, None, 0), ("MuJoCo, 10 ms", 0.010, None, 0),
                ("MuJoCo, 10 ms, hand x3", 0.010, {"panda_hand": 3.0}, 0), ("MuJoCo, 5 ms, delay 1", None, None, 1)]
    rows = []
    for label, dt, scale, delay in settings:
        for rate in (None, RATE):
            outs = []
            for off in offsets:
                spec = PlantSpec(kind="mujoco", scale_mass=scale or (), torque_rate=rate, delay=delay)
                kw = {} if dt is None else {"dt": dt}
                run = run_reach(robot, offset_goal(robot, q0, off), q0, duration=4.0, plant=spec, generated=False,
                                **kw)
                o, res = run.outcome, run.result
                ctl_cost = run.reach.problem.cost_model.total(res.states, res.controls, run.reach.problem.dt) \
                    if np.isfinite(res.states).all() else float("inf")
                outs.append({"reached": o.reached, "time": o.time_to_goal, "error": o.final_position_error,
                             "cost": float(ctl_cost), "ms": res.compute_ms()["median"]})
            rows.append(_row("panda", label, rate, None, outs))
    return rows


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _row(case: str, label: str, rate, substeps, outs: list[dict]) -> dict:
    return {"case": case, "setting": label, "torques": "hold" if rate is None else f"{rate / 1e3:g} kHz",
            "substeps": substeps, "reached": sum(o["reached"] for o in outs), "runs": len(outs),
            "time_to_goal": _median([o["time"] for o in outs if o["reached"]]),
            "final_error": _median([o["error"] for o in outs]), "cost": _median([o["cost"] for o in outs]),
            "compute_ms": _median([o["ms"] for o in outs])}


def _fmt(v, spec: str) -> str:
    width = int(spec.split(".")[0])
    return format("-" if v is None else ("inf" if not np.isfinite(v) else format(v, spec)), f">{width}s")


def print_table(rows: list[dict]) -> None:
    print(f"{'case':9s} {'setting':26s} {'torques':8s} {'reached':>8s} {'t_goal[s]':>10s} {'final err':>10s} "
          f"{'cost':>10s} {'ms/upd':>7s}")
    for r in rows:
        print(f"{r['case']:9s} {r['setting']:26s} {r['torques']:8s} {r['reached']:>4d}/{r['runs']:<3d} "
              f"{_fmt(r['time_to_goal'], '10.2f')} {_fmt(r['final_error'], '10.2e')} {_fmt(r['cost'], '10.4g')} "
              f"{_fmt(r['compute_ms'], '7.2f')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="cartpole,panda")
    ap.add_argument("--quick", action="store_true", help="one start per row")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    t0 = time.time()
    rows = []
    cases = args.cases.split(",")
    if "cartpole" in cases:
        rows += cartpole_rows(args.quick)
    if "panda" in cases:
        rows += panda_rows(args.quick)
    print_table(rows)
    print(f"({time.time() - t0:.0f} s; medians over the runs of each row, time to goal over the runs that reached)")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
