"""Closed-loop simulation: a plant driven by receding-horizon feedback ``u = controller(t, x)``.

One control period ``ts`` per step ``i`` (``t = i ts``)::

    x      <- disturbance(t, x)                    (optional kick of the true state)
    y      =  x (+) n,  n ~ N(0, diag(sigma^2))    (measurement; y = x without noise)
    u[i]   =  controller(t, y)                     (the control computed)
    a[i]   =  u[i - delay]                         (the control applied; idle before)
    x      <- plant.step(x, a[i])                  (zero-order hold over ts)

    with torque_rate (:mod:`.torque_rate`):
    law    =  controller.between_updates(M, delay)  (M = ts * torque_rate samples; the rollout's gains)
    x      <- plant.step_with(law, x, M)           (u = law(m, x_m) at each sample m, held in between)
    a[i]   =  law(0, y)                            (the first torque, recorded)

    (stop)    why = stop(t + ts, x): the run ends with that reason  (optional, e.g. a fall)

An external force (``external_force(t, x)``, a push) is handed to a
:class:`~nvc_pin.sim.plants.ForcedPlant` before its step. The result
(:class:`~nvc_pin.sim.result.SimulationResult`) holds the true states ``x``, the applied controls
``a``, the timings of the controller (wall and CPU) and of the plant, and, on a
:class:`~nvc_pin.sim.plants.ContactPlant`, the touchdowns and the stance forces.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter, ShapeError
from ..validation import positive_float
from . import plants
from .plants.factory import own_model_record
from .result import SimulationResult, Trace
from .sensing import ActuationDelay, MeasurementNoise, check_delay, check_noise, check_seed
from .status import RunStatus
from .torque_rate import TorqueRate


def _disturbed(disturbance: Callable, t: float, x: np.ndarray, nx: int) -> np.ndarray | None:
    """``disturbance(t, x)`` checked: ``None`` when it is not finite."""
    x = np.asarray(disturbance(t, x), dtype=float)
    if x.shape != (nx,):
        raise ShapeError("the state returned by the disturbance", x.shape, f"({nx},)")
    return x if np.all(np.isfinite(x)) else None


def _divergence(x: np.ndarray, nq: int, max_velocity: float, t: float) -> tuple[RunStatus, str]:
    """``(COMPLETED, "")``, or ``(DIVERGED, why)`` for the state at ``t`` [s]."""
    if not np.all(np.isfinite(x)):
        return RunStatus.DIVERGED, f"non-finite state at t = {t:.3f} s"
    vmax = float(np.abs(x[nq:]).max(initial=0.0))
    if vmax > max_velocity:
        return RunStatus.DIVERGED, f"|v| = {vmax:.3g} > {max_velocity:g} at t = {t:.3f} s"
    return RunStatus.COMPLETED, ""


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


class _Loop:
    """One run's pieces: the controller, the plant's step, the sensor, the actuator, the trace."""

    def __init__(self, controller, plant, x: np.ndarray, steps: int, sigma, noise_seed, delay: int,
                 external_force: Callable | None, start_time: float, torque_rate: float | None = None):
        problem = controller.problem
        robot = self.robot = problem.robot
        self.controller, self.plant, self.ts, self.start_time = controller, plant, controller.dt, start_time
        if external_force is not None and not isinstance(plant, plants.ForcedPlant):
            raise InvalidParameter("plant", type(plant).__name__, "a plant that takes an external force "
                                   "(nvc_pin.sim.plants.ForcedPlant, e.g. HybridPlant) with external_force")
        self.external_force = external_force
        self.step, self.described = _plant_step(plant, problem, self.ts, x)
        self.contact = isinstance(plant, plants.ContactPlant)
        self.sensor = None if sigma is None else MeasurementNoise(robot, sigma, noise_seed)
        idle = np.clip(np.zeros(robot.nu), robot.u_min, robot.u_max)
        self.torque = None if torque_rate is None else TorqueRate(torque_rate, controller, plant, delay, idle,
                                                                  self.sensor)
        if self.torque is not None:
            self.described = {**self.described, **self.torque.describe()}
        self.actuator = ActuationDelay(delay, idle) if delay and self.torque is None else None
        self.trace = Trace(steps, robot, x, self.sensor is not None, bool(delay), self.contact)
        self.trace.times[0] = start_time

    def period(self, i: int, t: float, x: np.ndarray) -> np.ndarray:
        """Control step ``i`` at time ``t`` [s] from the true state ``x``: the state after it."""
        tr = self.trace
        y = x if self.sensor is None else self.sensor.measure(x)
        t0, c0 = time.perf_counter(), time.process_time()
        u = self.controller(t, y)
        tr.compute[i], tr.cpu[i] = time.perf_counter() - t0, time.process_time() - c0
        if self.external_force is not None:
            self.plant.set_external_force(self.external_force(t, x))
        t1 = time.perf_counter()
        if self.torque is None:
            applied = u if self.actuator is None else self.actuator.push(u)
            x_next = self.step(x, applied)
        else:
            x_next, applied = self.torque.step(x, y)
        tr.plant[i] = time.perf_counter() - t1
        if self.contact:
            tr.contact[i] = self.plant.stance_force()
            tr.events.extend((t + s, i) for s in self.plant.touchdowns())
        tr.record(i, t + self.ts, x_next, applied, self.controller.last_info, y, u)
        return x_next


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
    stop: Callable[[float, np.ndarray], str | None] | None = None,
    external_force: Callable[[float, np.ndarray], object] | None = None,
    start_time: float = 0.0,
    torque_rate: float | None = None,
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
        stop: ``stop(t, x)`` after each step, with the time [s] and the true state reached: a
            reason (text) ends the run with :attr:`~nvc_pin.sim.status.RunStatus.STOPPED` and
            the reason ``"<reason> at t = <t> s"``; ``None`` goes on.
        external_force: ``external_force(t, x)`` before each plant step: the force the plant
            (a :class:`~nvc_pin.sim.plants.ForcedPlant`) adds over that step, or ``None``.
        start_time: the time [s] of the first step (a replay from the middle of a run).
        torque_rate: ``None`` (default): zero-order hold of each control over its period. A rate
            [Hz] (e.g. ``1000.0``): between updates the plant applies the controller's law
            (``controller.between_updates``: NVC's feedback rollout ``clip(v + K (x (-) xbar(s)))``,
            else a hold) at ``ts * torque_rate`` samples per period (:mod:`~nvc_pin.sim.torque_rate`);
            the plant's steps must give the rate (a :class:`~nvc_pin.sim.plants.torque.TorquePlant`;
            ``plant=None`` has none). With a delay the law of an update reads its plan ``delay``
            periods on; with noise every sample sees a noisy measurement. ``controls`` records the
            first torque of each period; the plant record gains ``torque_rate`` and ``torque_samples``.

    Raises:
        InvalidParameter: a duration shorter than one period, a plant of another period, an
            external force on a plant that takes none, a negative sigma, a bad seed, a delay
            that is not an integer ``>= 0``, or a torque rate that is not a finite number > 0, that
            the plant's steps do not give (the valid ones listed), or on ``plant=None``.
        ShapeError: ``noise`` of a size other than 1 or ``2 nv``, or a disturbance's state of the wrong size.
    """
    x, steps = _checked_start(controller, x0, duration, max_velocity)
    robot = controller.problem.robot
    sigma, noise_seed, delay = check_noise(noise, robot), check_seed(noise_seed), check_delay(delay)
    loop = _Loop(controller, plant, x, steps, sigma, noise_seed, delay, external_force, float(start_time),
                 torque_rate)
    bar = _progress_bar(steps, f"{controller.name} {robot.name}") if progress else None
    done, status, reason, wall, cpu = _run_and_release(loop, x, steps, disturbance, max_velocity, stop, callback,
                                                       bar)
    return loop.trace.result(done, robot=robot, controller_name=controller.name, ts=loop.ts, status=status,
                             reason=reason, plant=loop.described, noise=sigma, noise_seed=noise_seed, delay=delay,
                             wall_time=wall, cpu_time=cpu)


def _run_and_release(loop: _Loop, x, steps, disturbance, max_velocity, stop, callback, bar):
    """:func:`_run`, then the progress bar closed and the external force removed, whatever happened."""
    try:
        return _run(loop, x, steps, disturbance, max_velocity, stop, callback, bar)
    finally:
        if bar is not None:
            bar.close()
        if loop.external_force is not None:
            loop.plant.set_external_force(None)


def _checked_start(controller, x0, duration: float, max_velocity: float) -> tuple[np.ndarray, int]:
    """The checked initial state and the number of control steps of ``duration`` [s]."""
    problem, ts = controller.problem, controller.dt
    duration = positive_float(duration, "duration")
    x = problem.check_x0(x0)
    positive_float(max_velocity, "max_velocity")
    steps = int(round(duration / ts))
    if steps < 1:
        raise InvalidParameter("duration", duration, f"at least one control period ts = {ts:g} s")
    return x, steps


def _progress_bar(steps: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=steps, unit="step", desc=desc, leave=False, disable=None)


def _run(loop: _Loop, x: np.ndarray, steps: int, disturbance, max_velocity: float, stop, callback, bar):
    """The steps of :func:`simulate`: ``(steps done, status, reason, wall [s], CPU [s])``."""
    ts, nx, nq = loop.ts, loop.robot.nx, loop.robot.nq
    status, reason, done = RunStatus.COMPLETED, "", 0
    wall0 = t_prev = time.perf_counter()
    cpu0 = time.process_time()
    for i in range(steps):
        t = loop.start_time + i * ts
        if disturbance is not None:
            xd = _disturbed(disturbance, t, x, nx)
            if xd is None:
                status, reason = RunStatus.DIVERGED, f"non-finite state after the disturbance at t = {t:.3f} s"
                break
            if not np.array_equal(xd, x):
                loop.trace.disturbed.append(t)
            x = xd
        x = loop.period(i, t, x)
        done = i + 1
        if callback is not None:
            callback(i, t, x, loop.trace.controls[i])
        if bar is not None:
            bar.update(1)
        status, reason = _divergence(x, nq, max_velocity, t + ts)
        if status is RunStatus.COMPLETED and stop is not None:
            why = stop(t + ts, x)
            if why is not None:
                status, reason = RunStatus.STOPPED, f"{why} at t = {t + ts:.2f} s"
        now = time.perf_counter()
        loop.trace.loop[i], t_prev = now - t_prev, now
        if status is not RunStatus.COMPLETED:
            break
    return done, status, reason, time.perf_counter() - wall0, time.process_time() - cpu0
