"""The record of a closed-loop run (:class:`SimulationResult`) and the preallocated trace that fills it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.base import UpdateInfo
from ..model.robot import Robot
from .sensing import sensing_record
from .statistics import time_stats_ms
from .status import RunStatus, status_text


@dataclass
class SimulationResult:
    """A closed-loop run, of any robot on any plant.

    Attributes:
        times: (K+1,) [s]; states: (K+1, nq+nv) the plant's (true) states; controls: (K, nu)
        applied over ``[times[i], times[i+1]]``; costs: (K,) cost of the plan kept at each step;
        default_costs: (K,) cost of the default (shifted) plan; compute_times: (K,) [s] wall
        time of each control update; cpu_times: (K,) [s] this process's CPU time of each update;
        plant_times: (K,) [s] wall time of each plant step; loop_times: (K,) [s] wall time of
        each whole control period (controller, plant and bookkeeping); wall_time, cpu_time:
        [s] of the whole loop; accepted: (K,) whether the update changed the plan;
        status: a :class:`~nvc_pin.sim.status.RunStatus`, reason: why the run ended early
        (``""`` when it completed; :attr:`status_text` joins them); plant: the plant's
        :meth:`~nvc_pin.sim.plants.Plant.describe`; noise: the measurement noise's tangent-space
        standard deviations (2 nv,) or ``None``, drawn from ``noise_seed``; delay: actuation
        delay [control periods]; measured_states: (K, nq+nv) what the controller saw at each
        step (``None`` without noise: ``states[:-1]``); commanded_controls: (K, nu) what the
        controller computed at each step (``None`` without delay: ``controls``);
        contact_forces: (K, 3) [N] the stance force the plant reported after each step (a
        :class:`~nvc_pin.sim.plants.ContactPlant`, else ``None``); events: ``(t [s], i)`` per
        touchdown, at time ``t`` inside step ``i`` (the state after it is ``states[i + 1]``);
        disturbance_times: [s] the steps at which the disturbance changed the state.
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
    status: RunStatus = RunStatus.COMPLETED
    reason: str = ""
    events: list = field(default_factory=list)
    plant: dict = field(default_factory=dict)
    noise: np.ndarray | None = None
    noise_seed: int | tuple[int, ...] = 0
    delay: int = 0
    measured_states: np.ndarray | None = None
    commanded_controls: np.ndarray | None = None
    cpu_times: np.ndarray | None = None
    plant_times: np.ndarray | None = None
    loop_times: np.ndarray | None = None
    wall_time: float = 0.0
    cpu_time: float = 0.0
    contact_forces: np.ndarray | None = None
    disturbance_times: list = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        """Whether the run stopped early (diverged, or its stop predicate fired)."""
        return self.status is not RunStatus.COMPLETED

    @property
    def status_text(self) -> str:
        """The status as one line (:func:`~nvc_pin.sim.status.status_text`), as the JSON records hold it."""
        return status_text(self.status, self.reason)

    def compute_ms(self) -> dict:
        """Median, p90 and max compute time per control step [ms]."""
        return time_stats_ms(self.compute_times)

    def realtime_factor(self) -> float:
        """Simulated time over controller compute time (> 1: faster than real time)."""
        total = float(self.compute_times.sum())
        return float(self.ts * self.compute_times.size / total) if total > 0 else float("inf")

    def plant_record(self) -> dict:
        """``{**plant, "noise", "noise_seed", "delay"}``: what the controller drove and saw, JSON-ready."""
        return {**self.plant, **sensing_record(self.noise, self.noise_seed, self.delay)}

    def summary(self) -> dict:
        """A JSON-serialisable summary."""
        return {
            "robot": self.robot.name,
            "controller": self.controller_name,
            "status": self.status_text,
            "duration": float(self.times[-1] - self.times[0]),
            "control_steps": int(self.controls.shape[0]),
            "final_state": self.states[-1].tolist(),
            "final_cost": float(self.costs[-1]) if self.costs.size else float("nan"),
            "max_abs_u": np.abs(self.controls).max(axis=0).tolist() if self.controls.size else [],
            "accepted_fraction": float(self.accepted.mean()) if self.accepted.size else 0.0,
            "compute_ms_per_step": self.compute_ms(),
            "realtime_factor": self.realtime_factor(),
            "plant": self.plant_record(),
        }


class Trace:
    """The preallocated record of a run of at most ``steps`` control steps."""

    def __init__(self, steps: int, robot: Robot, x0: np.ndarray, measured: bool, commanded: bool, contact: bool):
        self.times = np.zeros(steps + 1)
        self.states = np.zeros((steps + 1, robot.nx))
        self.states[0] = x0
        self.controls = np.zeros((steps, robot.nu))
        self.costs = np.zeros(steps)
        self.defaults = np.zeros(steps)
        self.compute = np.zeros(steps)
        self.cpu = np.zeros(steps)
        self.plant = np.zeros(steps)
        self.loop = np.zeros(steps)
        self.accepted = np.zeros(steps, dtype=bool)
        self.measured = np.zeros((steps, robot.nx)) if measured else None
        self.commanded = np.zeros((steps, robot.nu)) if commanded else None
        self.contact = np.zeros((steps, 3)) if contact else None
        self.events: list[tuple[float, int]] = []
        self.disturbed: list[float] = []

    def record(self, i: int, t_next: float, x_next: np.ndarray, applied: np.ndarray, info: UpdateInfo,
               measured: np.ndarray, commanded: np.ndarray) -> None:
        """Step ``i``: the state reached at ``t_next`` [s], the control applied, the update's
        costs, and (when kept) what the controller saw and the control it computed."""
        self.costs[i], self.defaults[i], self.accepted[i] = info.J, info.J_default, info.accepted
        if self.commanded is not None:
            self.commanded[i] = commanded
        if self.measured is not None:
            self.measured[i] = measured
        self.controls[i] = applied
        self.times[i + 1] = t_next
        self.states[i + 1] = x_next

    def result(self, done: int, **kw) -> SimulationResult:
        """The first ``done`` steps as a :class:`SimulationResult` (``kw``: the other fields)."""

        def cut(a):
            return None if a is None else a[:done]

        return SimulationResult(
            times=self.times[: done + 1], states=self.states[: done + 1], controls=self.controls[:done],
            costs=self.costs[:done], default_costs=self.defaults[:done], compute_times=self.compute[:done],
            cpu_times=self.cpu[:done], plant_times=self.plant[:done], loop_times=self.loop[:done],
            accepted=self.accepted[:done], measured_states=cut(self.measured),
            commanded_controls=cut(self.commanded), contact_forces=cut(self.contact), events=self.events,
            disturbance_times=self.disturbed, **kw,
        )
