"""Closed-loop reaches on a plant: one goal (:func:`run_reach`) and a sweep of random goals (:func:`sweep_goals`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.robot import Robot
from ...sim.closed_loop import SimulationResult, simulate
from ...sim.plants import PlantSpec
from ...validation import check_count, positive_float
from .outcome import POSITION_TOL, VELOCITY_TOL, ReachOutcome, reach_outcome
from .postures import random_goals, start_posture
from .problem import Reach, reach_problem

#: Simulated time of a reach [s].
DURATION = 6.0


@dataclass
class ReachRun:
    """One closed-loop reach: the :class:`~.problem.Reach`, the run and its :class:`~.outcome.ReachOutcome`."""

    reach: Reach
    result: SimulationResult
    outcome: ReachOutcome
    plant_kind: str = "rk4"

    def summary(self) -> dict:
        """JSON-ready: the run's summary, the outcome, the settings, the goal and the start."""
        s = self.result.summary()
        s["plant"] = {"kind": self.plant_kind, **s["plant"]}
        s.update(self.outcome.as_dict())
        s["settings"] = self.reach.settings.as_dict()
        s["goal"] = self.reach.x_goal.tolist()
        s["start"] = self.reach.x_start.tolist()
        s["realtime"] = bool(s["compute_ms_per_step"]["median"] < 1e3 * self.reach.problem.dt)
        return s


def run_reach(robot: Robot, goal_q, start_q=None, *, duration: float = DURATION, plant: PlantSpec | str = "rk4",
              tol: float = POSITION_TOL, velocity_tol: float = VELOCITY_TOL, progress: bool = False,
              reach: Reach | None = None, **settings) -> ReachRun:
    """Reach ``goal_q`` from ``start_q`` with the defaults of :func:`~.problem.reach_problem`.

    Args:
        robot: a fixed-base robot; goal_q, start_q: postures (:func:`~.postures.configuration`).
        duration: simulated time [s].
        plant: a :class:`~nvc_pin.sim.plants.PlantSpec` or a plant kind (``"rk4"``, ``"mujoco"``, ``"model"``).
        tol, velocity_tol: the outcome's tolerances (:func:`~.outcome.reach_outcome`).
        progress: a progress bar.
        reach: a prepared :class:`~.problem.Reach` instead of building one (then ``goal_q``,
            ``start_q`` and ``settings`` are ignored).
        **settings: :func:`~.problem.reach_problem`'s keyword options (``dt``, ``horizon``, ...).
    """
    spec = plant if isinstance(plant, PlantSpec) else PlantSpec(kind=plant)
    if reach is None:
        reach = reach_problem(robot, goal_q, start_q, **settings)
    built = spec.build(robot, reach.problem.dt)
    result = simulate(reach.controller(), reach.x_start, positive_float(duration, "duration"), plant=built,
                      progress=progress, **spec.sim_options())
    return ReachRun(reach, result, reach_outcome(result, reach.x_goal, tol, velocity_tol), spec.kind)


def sweep_goals(robot: Robot, count: int, seed: int = 0, *, low: float = 0.4, high: float = 0.8,
                duration: float = DURATION, plant: PlantSpec | str = "rk4", start_q=None,
                tol: float = POSITION_TOL, velocity_tol: float = VELOCITY_TOL, progress: bool = False,
                **settings) -> dict:
    """Reach ``count`` random goals (:func:`~.postures.random_goals`: every joint ``U(low, high)`` [rad]
    from the start with a random sign, clipped a margin inside the limits), each from the start at rest.

    Returns:
        JSON-ready ``{"robot", "count", "seed", "low", "high", "duration", "plant", "reached",
        "fraction_reached", "time_to_goal" {median, max}, "final_position_error_max",
        "max_limit_violation", "compute_ms_per_step" {median, p90} (over all steps of all runs),
        "realtime", "runs": [per goal: goal, reached, time_to_goal, final errors, limit violation,
        compute median, status]}``.
    """
    count = check_count("count", count, 1)
    spec = plant if isinstance(plant, PlantSpec) else PlantSpec(kind=plant)
    q0 = start_posture(robot) if start_q is None else start_q
    goals = random_goals(robot, q0, count, seed, low, high)
    runs, compute, dts = [], [], []
    for qg in goals:
        run = run_reach(robot, qg, q0, duration=duration, plant=spec, tol=tol, velocity_tol=velocity_tol,
                        progress=progress, **settings)
        o = run.outcome
        compute.append(run.result.compute_times)
        dts.append(run.reach.problem.dt)
        runs.append({"goal": qg.tolist(), "reached": o.reached, "time_to_goal": o.time_to_goal,
                     "final_position_error": o.final_position_error, "final_velocity": o.final_velocity,
                     "max_limit_violation": o.max_limit_violation, "limit_violation_joint": o.limit_violation_joint,
                     "dt": run.reach.problem.dt, "compute_ms_median": run.result.compute_ms()["median"],
                     "status": o.status})
    times = [r["time_to_goal"] for r in runs if r["reached"]]
    c = np.concatenate(compute) * 1e3
    reached = sum(r["reached"] for r in runs)
    return {
        "robot": robot.name, "count": count, "seed": seed, "low": low, "high": high, "duration": duration,
        "plant": spec.kind, "reached": reached, "fraction_reached": reached / count,
        "time_to_goal": {"median": float(np.median(times)) if times else None, "max": max(times) if times else None},
        "final_position_error_max": max(r["final_position_error"] for r in runs),
        "max_limit_violation": max(r["max_limit_violation"] for r in runs),
        "compute_ms_per_step": {"median": float(np.median(c)), "p90": float(np.percentile(c, 90))},
        "realtime": bool(all(r["compute_ms_median"] < 1e3 * r["dt"] for r in runs)),
        "runs": runs,
    }
