"""Closed-loop simulation: a plant driven by receding-horizon feedback ``u = controller(t, x)``."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .discretization import make_discretization
from .exceptions import InvalidParameter, ShapeError
from .robot import Robot
from .validation import check_count, positive_float


class Plant:
    """The simulated robot: ``substeps`` steps of a scheme per control period ``ts``.

    Args:
        robot: the robot.
        ts: control period [s]; the control is held over it.
        scheme: ``"euler"`` or ``"rk4"``.
        substeps: integration steps per period.
    """

    def __init__(self, robot: Robot, ts: float, scheme: str = "euler", substeps: int = 1):
        self.robot = robot
        self.ts = positive_float(ts, "ts")
        self.substeps = check_count("substeps", substeps, 1)
        self.scheme = make_discretization(robot, self.ts / self.substeps, scheme)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one control period under the constant control ``u``."""
        for _ in range(self.substeps):
            x = self.scheme.step(x, u)
        return x


@dataclass
class SimulationResult:
    """A closed-loop run.

    Attributes:
        times: (K+1,) [s]; states: (K+1, nq+nv); controls: (K, nu) applied over
        ``[times[i], times[i+1]]``; costs: (K,) cost of the plan kept at each step;
        default_costs: (K,) cost of the default (shifted) plan; compute_times: (K,) [s] of
        each control update; accepted: (K,) whether the update changed the plan;
        status: ``"completed"`` or ``"diverged: <why>"``.
    """

    robot: Robot
    controller_name: str
    ts: float
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    costs: np.ndarray
    default_costs: np.ndarray
    compute_times: np.ndarray
    accepted: np.ndarray
    status: str = "completed"
    events: list = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        """Whether the run stopped early."""
        return self.status != "completed"

    def compute_ms(self) -> dict:
        """Median, p90 and max compute time per control step [ms]."""
        c = self.compute_times * 1e3
        if c.size == 0:
            return {"median": float("nan"), "p90": float("nan"), "max": float("nan")}
        return {"median": float(np.median(c)), "p90": float(np.percentile(c, 90)), "max": float(c.max())}

    def realtime_factor(self) -> float:
        """Simulated time over controller compute time (> 1: faster than real time)."""
        total = float(self.compute_times.sum())
        return float(self.ts * self.compute_times.size / total) if total > 0 else float("inf")

    def summary(self) -> dict:
        """A JSON-serialisable summary."""
        return {
            "robot": self.robot.name,
            "controller": self.controller_name,
            "status": self.status,
            "duration": float(self.times[-1] - self.times[0]),
            "control_steps": int(self.controls.shape[0]),
            "final_state": self.states[-1].tolist(),
            "final_cost": float(self.costs[-1]) if self.costs.size else float("nan"),
            "max_abs_u": np.abs(self.controls).max(axis=0).tolist() if self.controls.size else [],
            "accepted_fraction": float(self.accepted.mean()) if self.accepted.size else 0.0,
            "compute_ms_per_step": self.compute_ms(),
            "realtime_factor": self.realtime_factor(),
        }


def simulate(
    controller,
    x0: npt.ArrayLike,
    duration: float,
    plant: Plant | None = None,
    disturbance: Callable[[float, np.ndarray], np.ndarray] | None = None,
    max_velocity: float = 1e3,
    progress: bool = False,
    callback: Callable[[int, float, np.ndarray, np.ndarray], None] | None = None,
) -> SimulationResult:
    """Run ``controller`` in closed loop for ``duration`` seconds from ``x0``.

    Args:
        controller: a receding-horizon controller (``u = controller(t, x)``, with ``dt``,
            ``problem`` and ``last_info``).
        x0: initial state (nq+nv,).
        duration: simulated time [s].
        plant: the simulated robot; default the controller's own discretization
            (nominal model, no mismatch).
        disturbance: ``x <- disturbance(t, x)`` applied before each control step (kicks).
        max_velocity: a velocity above this [rad/s, m/s] counts as divergence.
        progress: show a tqdm progress bar.
        callback: called as ``callback(i, t, x, u)`` after each control step.
    """
    problem = controller.problem
    robot = problem.robot
    ts = controller.dt
    duration = positive_float(duration, "duration")
    x = problem.check_x0(x0)
    positive_float(max_velocity, "max_velocity")
    steps = int(round(duration / ts))
    if steps < 1:
        raise InvalidParameter("duration", duration, f"at least one control period ts = {ts:g} s")
    step = plant.step if plant is not None else problem.discretization.step
    times = np.zeros(steps + 1)
    states = np.zeros((steps + 1, robot.nx))
    controls = np.zeros((steps, robot.nu))
    costs = np.zeros(steps)
    defaults = np.zeros(steps)
    compute = np.zeros(steps)
    accepted = np.zeros(steps, dtype=bool)
    states[0] = x
    status = "completed"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"{controller.name} {robot.name}", leave=False, disable=None)
    done = 0
    for i in range(steps):
        t = i * ts
        if disturbance is not None:
            x = np.asarray(disturbance(t, x), dtype=float)
            if x.shape != (robot.nx,):
                raise ShapeError("the state returned by the disturbance", x.shape, f"({robot.nx},)")
            if not np.all(np.isfinite(x)):
                status = f"diverged: non-finite state after the disturbance at t = {t:.3f} s"
                break
        t0 = time.perf_counter()
        u = controller(t, x)
        compute[i] = time.perf_counter() - t0
        info = controller.last_info
        costs[i], defaults[i], accepted[i] = info.J, info.J_default, info.accepted
        controls[i] = u
        x = step(x, u)
        times[i + 1] = t + ts
        states[i + 1] = x
        done = i + 1
        if callback is not None:
            callback(i, t, x, u)
        if bar is not None:
            bar.update(1)
        if not np.all(np.isfinite(x)):
            status = f"diverged: non-finite state at t = {t + ts:.3f} s"
            break
        vmax = float(np.abs(x[robot.nq :]).max(initial=0.0))
        if vmax > max_velocity:
            status = f"diverged: |v| = {vmax:.3g} > {max_velocity:g} at t = {t + ts:.3f} s"
            break
    if bar is not None:
        bar.close()
    return SimulationResult(
        robot=robot, controller_name=controller.name, ts=ts, times=times[: done + 1], states=states[: done + 1],
        controls=controls[:done], costs=costs[:done], default_costs=defaults[:done], compute_times=compute[:done],
        accepted=accepted[:done], status=status,
    )
