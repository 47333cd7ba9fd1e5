"""Torques at a rate finer than the control period in :func:`~nvc_pin.sim.closed_loop.simulate` (``torque_rate``).

Each control period the controller updates from the measured state and hands over its law between
updates (``controller.between_updates(samples, delay)``, :mod:`~nvc_pin.control.torque_law`: the feedback
rollout's ``clip(v_j + K_j (x (-) xbar(s)))`` for NVC, a zero-order hold for a controller without gains); the
plant applies it ``samples = ts * torque_rate`` times per period (``plant.step_with``,
:mod:`~nvc_pin.sim.plants.torque`). What the law sees:

* at the period's first sample, the measurement the update of that period saw (so on the nominal
  the first torque is the control the update returned);
* at the later samples, new measurements of the true state: exact without noise, else with the same
  noise from a second stream (:meth:`~nvc_pin.sim.sensing.MeasurementNoise.measure_between`).

With an actuation delay of ``d`` periods the law of the update at period ``i`` acts over period
``i + d`` and reads the plan ``d`` periods on (the nominal of the time it acts at); until the first
arrives, the idle control is held. The run's record keeps one control per period: the first torque.
A torque that is not finite ends the run as diverged (:meth:`TorqueRate.step`), as under the hold.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..control.torque_law import HeldTorque
from ..exceptions import InvalidParameter, NonFiniteError
from .plants.torque import TorquePlant
from .sensing import MeasurementNoise


class SensedLaw:
    """A law that sees the sensor's measurements (see the module); :attr:`first` is its first torque."""

    def __init__(self, law, y: np.ndarray, sensor: MeasurementNoise | None):
        self.law, self.y, self.sensor = law, y, sensor
        self.first: np.ndarray | None = None

    def __call__(self, i: int, x: np.ndarray) -> np.ndarray:
        if i == 0:
            u = self.law(0, self.y)
            self.first = np.array(u, dtype=float)
            return u
        return self.law(i, x if self.sensor is None else self.sensor.measure_between(x))


class TorqueRate:
    """The torque rate of one run: the samples per period, the line of delayed laws, the sensor.

    Args:
        rate: torques per second [Hz]; controller: the receding-horizon controller;
        plant: the plant (a :class:`~nvc_pin.sim.plants.torque.TorquePlant`); delay: actuation delay
        [periods]; idle: the control held while the delayed laws arrive; sensor: the measurement noise or ``None``.

    Raises:
        InvalidParameter: no plant (the controller's own model has no steps inside a period), a plant
            without ``step_with``, a controller without ``between_updates``, or a rate the plant's steps
            do not give (the message lists the valid ones).
    """

    def __init__(self, rate: float, controller, plant, delay: int, idle: np.ndarray,
                 sensor: MeasurementNoise | None):
        if plant is None:
            raise InvalidParameter("torque_rate", rate, "None with plant=None: the controller's own model steps "
                                   "once per period, with no step inside it to apply a torque at; give a plant "
                                   "with substeps (e.g. make_plant('rk4', robot, ts, substeps=10) or 'mujoco')")
        if not isinstance(plant, TorquePlant):
            raise InvalidParameter("plant", type(plant).__name__, "a plant with step_with(law, x, samples) "
                                   "(ModelPlant, MujocoPlant, HybridPlant) with a torque_rate, or torque_rate=None")
        if not callable(getattr(controller, "between_updates", None)):
            raise InvalidParameter("controller", type(controller).__name__, "a controller with between_updates() "
                                   "(a RecedingHorizonController) with a torque_rate, or torque_rate=None")
        self.samples = plant.torque_samples(rate)
        self.rate = float(rate)
        self.controller, self.plant, self.delay, self.sensor = controller, plant, int(delay), sensor
        self._line: deque = deque(HeldTorque(idle) for _ in range(self.delay))
        self._line_idle = np.asarray(idle, dtype=float)

    def law(self, y: np.ndarray) -> SensedLaw:
        """The law over this period (the update's own, or the one of ``delay`` periods ago) seeing ``y``
        at the first sample; call it right after the controller's update."""
        law = self.controller.between_updates(self.samples, self.delay)
        if self.delay:
            self._line.append(law)
            law = self._line.popleft()
        return SensedLaw(law, y, self.sensor)

    def step(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(the state one period after x, the first torque applied)``.

        A law whose torque is not finite (a controller whose plan went non-finite: its hold) gives a
        non-finite state, which the loop records as a divergence, as a plant under the zero-order hold
        of that control does.
        """
        law = self.law(y)
        try:
            x_next = self.plant.step_with(law, x, self.samples)
        except NonFiniteError:
            x_next = np.full(np.shape(x), np.nan)
        first = law.first if law.first is not None else np.full(np.shape(self._line_idle), np.nan)
        return x_next, first

    def describe(self) -> dict:
        """``{"torque_rate" [Hz], "torque_samples" (per period)}``."""
        return {"torque_rate": self.rate, "torque_samples": self.samples}
