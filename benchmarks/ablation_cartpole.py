"""What makes the cart-pole NVC follow a plant that is not its model: one change at a time.

Each row is the robust default (:class:`nvc_pin.systems.cartpole.CartPoleParams`) with one ingredient
taken away, or the paper's setting (``CartPoleParams.paper()``); each column a scenario on a
plant that differs from the controller's semi-implicit Euler model: RK4 with 5 substeps or
MuJoCo (RK4, 1 ms) loading the same URDF, the pole's mass scaled, from hanging (theta0 = pi) or
from near upright. A cell is the time [s] after which the pole stays inverted (|theta| < 0.1 rad,
|thetadot| < 0.5 rad/s, |x_c| < 0.5 m over the last second), or ``-`` when it never does.

Prints one table (and the median compute per control step of each row). Run:
``python benchmarks/ablation_cartpole.py [--plants rk4,mujoco] [--jobs 2] [--json F]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from dataclasses import fields, replace

import numpy as np

from nvc_pin.control import NVCSettings
from nvc_pin.experiments.parallel import parallel_map
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state, inversion_outcome

#: scenario name -> (theta0 [rad], force limit [N], pole mass factor of the plant, duration [s])
SCENARIOS = {
    "pi, 20 N": (np.pi, 20.0, 1.0, 15.0),
    "pi, 5 N": (np.pi, 5.0, 1.0, 15.0),
    "pi, 20 N, pole x1.2": (np.pi, 20.0, 1.2, 15.0),
    "pi, 20 N, pole x0.8": (np.pi, 20.0, 0.8, 15.0),
    "pi, 5 N, pole x1.2": (np.pi, 5.0, 1.2, 20.0),
    "0.05 rad, 20 N, pole x1.2": (0.05, 20.0, 1.2, 4.0),
}

#: row name -> changes to the robust default (``"paper"``: CartPoleParams.paper())
ROWS = {
    "robust default": {},
    "open-loop rollout": {"rollout": "open", "iterate": "always", "first_step": "full"},
    "gains every step": {"gain_every": 1},
    "2 iterations per step": {"iterations": 2},
    "1 iteration per step": {"iterations": 1},
    "always 3 iterations": {"iterate": "always"},
    "no interpolated step": {"first_step": "full"},
    "gamma 0.1": {"gamma": 0.1},
    "gamma 0.1 + always 3 iterations + no interpolation": {"gamma": 0.1, "iterate": "always", "first_step": "full"},
    "no terminal value": {"terminal_R": None},
    "no control cost": {"R_u": None},
    "paper (Table II)": "paper",
}


def params_of(row: str, u_max: float) -> CartPoleParams:
    """The settings of ``row`` with the force limit ``u_max`` [N]."""
    changes = ROWS[row]
    if changes == "paper":
        return CartPoleParams.paper(u_max=u_max)
    p = CartPoleParams(u_max=u_max)
    options = {f.name for f in fields(NVCSettings)}
    nvc = p.nvc.replace(**{k: v for k, v in changes.items() if k in options})
    return replace(p, nvc=nvc, **{k: v for k, v in changes.items() if k not in options})


def cell(item) -> dict:
    """One closed loop: ``item = (row, scenario, plant kind)``."""
    row, scenario, kind = item
    theta0, u_max, mass, duration = SCENARIOS[scenario]
    ctl = cartpole_nvc(params_of(row, u_max))
    robot = ctl.problem.robot
    scale = {"pole": mass} if mass != 1.0 else None
    plant = make_plant(kind, robot, ctl.dt, scale_mass=scale)
    res = simulate(ctl, initial_state(robot, theta0), duration, plant=plant)
    out = inversion_outcome(res)
    return {"row": row, "scenario": scenario, "plant": kind, "converged_at": out["converged_at"],
            "success": out["success"], "compute_ms_median": float(np.median(res.compute_times) * 1e3)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plants", default="rk4,mujoco", help="comma-separated plant kinds (rk4, mujoco)")
    ap.add_argument("--rows", default=",".join(ROWS), help="comma-separated rows")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = args.rows.split(",")
    items = [(r, s, k) for k in args.plants.split(",") for r in rows for s in SCENARIOS]
    results = parallel_map(cell, items, jobs=args.jobs)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    print(f"{datetime.datetime.now().isoformat(timespec='seconds')}, {machine}")
    for kind in args.plants.split(","):
        print(f"\nplant: {kind} (controller: semi-implicit Euler, 5 ms)")
        print("| setting | " + " | ".join(SCENARIOS) + " | compute/step [ms] |")
        print("|---" * (len(SCENARIOS) + 2) + "|")
        for r in rows:
            cells = [c for c in results if c["row"] == r and c["plant"] == kind]
            txt = [f"{c['converged_at']:.2f}" if c["success"] else "-" for c in cells]
            ms = np.median([c["compute_ms_median"] for c in cells])
            print(f"| {r} | " + " | ".join(txt) + f" | {ms:.2f} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"machine": machine, "date": datetime.date.today().isoformat(), "cells": results,
                       "command": "python benchmarks/ablation_cartpole.py " + " ".join(sys.argv[1:] if argv is None else argv)}, fh, indent=1)


if __name__ == "__main__":
    main()
