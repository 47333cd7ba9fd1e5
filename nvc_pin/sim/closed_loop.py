"""Closed-loop simulation: a plant driven by receding-horizon feedback ``u = controller(t, x)``.

One control period ``ts`` per step ``i`` (``t = i ts``)::

    x      <- disturbance(t, x)                    (optional kick of the true state)
    y      =  x (+) n,  n ~ N(0, diag(sigma^2))    (measurement; y = x without noise)
    u[i]   =  controller(t, y)                     (the control computed)
    a[i]   =  u[i - delay]                         (the control applied; idle before)
    x      <- plant.step(x, a[i])                  (zero-order hold over ts)

The result holds the true states ``x`` and the applied controls ``a``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter, ShapeError
from ..model.robot import Robot
from ..validation import positive_float
from . import plants
from .plants import ModelPlant
from .plants.factory import own_model_record
from .sensing import ActuationDelay, MeasurementNoise, check_delay, check_noise, check_seed, sensing_record


class Plant(ModelPlant):
    """:class:`~nvc_pin.sim.plants.ModelPlant` with one semi-implicit Euler step per period by default.

    Args:
        robot: the robot.
        ts: control period [s]; the control is held over it.
        scheme: ``"euler"`` or ``"rk4"``.
        substeps: integration steps per period.
        scale_mass, damping: parameter changes, as in :class:`~nvc_pin.sim.plants.ModelPlant`.
    """

    def __init__(self, robot: Robot, ts: float, scheme: str = "euler", substeps: int = 1, scale_mass=None,
                 damping=None):
        super().__init__(robot, ts, scheme=scheme, substeps=substeps, scale_mass=scale_mass, damping=damping)


@dataclass
class SimulationResult:
    """A closed-loop run.

    Attributes:
        times: (K+1,) [s]; states: (K+1, nq+nv) the plant's (true) states; controls: (K, nu)
        applied over ``[times[i], times[i+1]]``; costs: (K,) cost of the plan kept at each step;
        default_costs: (K,) cost of the default (shifted) plan; compute_times: (K,) [s] of
        each control update; accepted: (K,) whether the update changed the plan;
        status: ``"completed"`` or ``"diverged: <why>"``; plant: the plant's
        :meth:`~nvc_pin.sim.plants.Plant.describe`; noise: the measurement noise's tangent-space
        standard deviations (2 nv,) or ``None``, drawn from ``noise_seed``; delay: actuation
        delay [control periods]; measured_states: (K, nq+nv) what the controller saw at each
        step (``None`` without noise: ``states[:-1]``); commanded_controls: (K, nu) what the
        controller computed at each step (``None`` without delay: ``controls``).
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
    plant: dict = field(default_factory=dict)
    noise: np.ndarray | None = None
    noise_seed: int | tuple[int, ...] = 0
    delay: int = 0
    measured_states: np.ndarray | None = None
    commanded_controls: np.ndarray | None = None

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

    def plant_record(self) -> dict:
        """``{**plant, "noise", "noise_seed", "delay"}``: what the controller drove and saw, JSON-ready."""
        return {**self.plant, **sensing_record(self.noise, self.noise_seed, self.delay)}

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
            "plant": self.plant_record(),
        }


class _Trace:
    """The preallocated record of a run of at most ``steps`` control steps."""

    def __init__(self, steps: int, robot: Robot, x0: np.ndarray, measured: bool, commanded: bool):
        self.times = np.zeros(steps + 1)
        self.states = np.zeros((steps + 1, robot.nx))
        self.states[0] = x0
        self.controls = np.zeros((steps, robot.nu))
        self.costs = np.zeros(steps)
        self.defaults = np.zeros(steps)
        self.compute = np.zeros(steps)
        self.accepted = np.zeros(steps, dtype=bool)
        self.measured = np.zeros((steps, robot.nx)) if measured else None
        self.commanded = np.zeros((steps, robot.nu)) if commanded else None

    def record(self, i: int, t_next: float, x_next: np.ndarray, applied: np.ndarray, info, measured: np.ndarray,
               commanded: np.ndarray) -> None:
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
        return SimulationResult(
            times=self.times[: done + 1], states=self.states[: done + 1], controls=self.controls[:done],
            costs=self.costs[:done], default_costs=self.defaults[:done], compute_times=self.compute[:done],
            accepted=self.accepted[:done], measured_states=None if self.measured is None else self.measured[:done],
            commanded_controls=None if self.commanded is None else self.commanded[:done], **kw,
        )


def _disturbed(disturbance: Callable, t: float, x: np.ndarray, nx: int) -> np.ndarray | None:
    """``disturbance(t, x)`` checked: ``None`` when it is not finite."""
    x = np.asarray(disturbance(t, x), dtype=float)
    if x.shape != (nx,):
        raise ShapeError("the state returned by the disturbance", x.shape, f"({nx},)")
    return x if np.all(np.isfinite(x)) else None


def _divergence(x: np.ndarray, nq: int, max_velocity: float, t: float) -> str:
    """``"completed"``, or why the state at ``t`` [s] counts as diverged."""
    if not np.all(np.isfinite(x)):
        return f"diverged: non-finite state at t = {t:.3f} s"
    vmax = float(np.abs(x[nq:]).max(initial=0.0))
    if vmax > max_velocity:
        return f"diverged: |v| = {vmax:.3g} > {max_velocity:g} at t = {t:.3f} s"
    return "completed"


def _plant_step(plant, problem, ts: float, x0: np.ndarray) -> tuple[Callable, dict]:
    """The one-period map and the description of ``plant`` (``None``: the controller's model).

    A full :class:`~nvc_pin.sim.plants.Plant` is checked against the control period and reset to
    ``x0``; any other object only needs ``step(x, u)``.
    """
    if plant is None:
        return problem.discretization.step, own_model_record(problem.discretization, ts)
    if not isinstance(plant, plants.Plant):
        if not callable(getattr(plant, "step", None)):
            raise InvalidParameter("plant", plant, "None, a Plant (e.g. from nvc_pin.sim.plants.make_plant) or an "
                                                   "object with step(x, u)")
        return plant.step, {"plant": type(plant).__name__}
    if abs(float(plant.ts) - ts) > 1e-9 * ts:
        raise InvalidParameter("plant.ts", plant.ts, f"the controller's control period ts = {ts:g} s")
    plant.reset(x0)
    return plant.step, plant.describe()


def simulate(
    controller,
    x0: npt.ArrayLike,
    duration: float,
    plant: plants.Plant | None = None,
    disturbance: Callable[[float, np.ndarray], np.ndarray] | None = None,
    max_velocity: float = 1e3,
    progress: bool = False,
    callback: Callable[[int, float, np.ndarray, np.ndarray], None] | None = None,
    *,
    noise: npt.ArrayLike | None = None,
    noise_seed: int | tuple[int, ...] = 0,
    delay: int = 0,
) -> SimulationResult:
    """Run ``controller`` in closed loop for ``duration`` seconds from ``x0`` (see the module's notes).

    Args:
        controller: a receding-horizon controller (``u = controller(t, x)``, with ``dt``,
            ``problem``, ``name`` and ``last_info``).
        x0: initial state (nq+nv,).
        duration: simulated time [s].
        plant: the simulated robot (a :class:`~nvc_pin.sim.plants.Plant`, or any object with
            ``step(x, u)`` over one control period); default the controller's own
            discretization (nominal model, no mismatch).
        disturbance: ``x <- disturbance(t, x)`` applied to the true state before each control step (kicks).
        max_velocity: a true velocity above this [rad/s, m/s] counts as divergence.
        progress: show a tqdm progress bar.
        callback: called as ``callback(i, t, x, u)`` after each control step, with the new true
            state ``x`` and the applied control ``u``.
        noise: measurement noise: standard deviations on the tangent space, a scalar or ``2 nv``
            values in the order ``(dq, dv)`` [rad or m, rad/s or m/s] (the cart-pole:
            ``(x_c, theta, xdot_c, thetadot)``); the controller sees ``x (+) n``. ``None``: exact.
        noise_seed: seed of the noise's ``numpy.random.Generator`` (an int, or a tuple of ints).
        delay: actuation delay [control periods]: the control computed at step ``i`` is applied
            over step ``i + delay``; the first ``delay`` steps apply the control nearest zero
            within the robot's limits.

    Raises:
        InvalidParameter: a duration shorter than one period, a plant of another period, a
            negative sigma, a bad seed, or a delay that is not an integer ``>= 0``.
        ShapeError: ``noise`` of a size other than 1 or ``2 nv``, or a disturbance's state of the wrong size.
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
    sigma, noise_seed, delay = check_noise(noise, robot), check_seed(noise_seed), check_delay(delay)
    step, described = _plant_step(plant, problem, ts, x)
    sensor = None if sigma is None else MeasurementNoise(robot, sigma, noise_seed)
    actuator = ActuationDelay(delay, np.clip(np.zeros(robot.nu), robot.u_min, robot.u_max)) if delay else None
    trace = _Trace(steps, robot, x, sensor is not None, actuator is not None)
    status = "completed"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"{controller.name} {robot.name}", leave=False, disable=None)
    done = 0
    for i in range(steps):
        t = i * ts
        if disturbance is not None:
            x = _disturbed(disturbance, t, x, robot.nx)
            if x is None:
                status = f"diverged: non-finite state after the disturbance at t = {t:.3f} s"
                break
        y = x if sensor is None else sensor.measure(x)
        t0 = time.perf_counter()
        u = controller(t, y)
        trace.compute[i] = time.perf_counter() - t0
        applied = u if actuator is None else actuator.push(u)
        x = step(x, applied)
        trace.record(i, t + ts, x, applied, controller.last_info, y, u)
        done = i + 1
        if callback is not None:
            callback(i, t, x, applied)
        if bar is not None:
            bar.update(1)
        status = _divergence(x, robot.nq, max_velocity, t + ts)
        if status != "completed":
            break
    if bar is not None:
        bar.close()
    return trace.result(done, robot=robot, controller_name=controller.name, ts=ts, status=status, plant=described,
                        noise=sigma, noise_seed=noise_seed, delay=delay)
