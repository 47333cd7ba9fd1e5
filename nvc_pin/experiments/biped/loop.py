"""The biped's closed loop: Table II's NVC, its plant, the start-up, pushes, all run by
:func:`~nvc_pin.sim.closed_loop.simulate`.

* :class:`BipedLoop`: the controller's robot, problem and NVC, and the plant (the hybrid model by
  RK4, :class:`~nvc_pin.sim.plants.HybridPlant`, or MuJoCo,
  :class:`~nvc_pin.sim.plants.MujocoBipedPlant`); :meth:`BipedLoop.run` walks, a fall ends the run.
* :class:`StartingController`: the NVC with the start-up of :attr:`BipedParams.startup` and
  :attr:`BipedParams.start_iterations` done at its first call (its time counts in that step).
* :func:`torso_push`: the generalized force of a horizontal push on the torso.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...control.nvc import NVC
from ...exceptions import InvalidParameter
from ...sim.closed_loop import simulate
from ...sim.plants.hybrid import HybridPlant
from ...sim.result import SimulationResult
from ...systems.biped import model as biped
from ...systems.biped.startup import BACKWARD_KICKS, DEFAULT_KICKS, StartupChoice, choose_kick, fall_reason
from .params import BipedParams

__all__ = ["BipedLoop", "StartingController", "torso_push"]


def torso_push(q: np.ndarray, force_x: float) -> np.ndarray:
    """``J^T F`` (5,) [N, N m] of a horizontal force ``force_x`` [N] on the torso mass point
    ``x = x_hip + 0.5 sin(q3)`` at the configuration ``q``."""
    tau = np.zeros(5)
    tau[0] = force_x
    tau[4] = 0.5 * np.cos(q[4]) * force_x
    return tau


class BipedLoop:
    """The pieces of a walk (:meth:`snapshot` / :meth:`restore` replay one from the middle).

    Attributes:
        robot: the controller's robot (Table II); problem, controller: its NVC.
        plant: a :class:`~nvc_pin.sim.plants.HybridPlant` (the hybrid model by RK4) or a
            :class:`~nvc_pin.sim.plants.MujocoBipedPlant`; both hand back states in the
            controller's labelling (leg 1 = stance leg) and report touchdowns and the stance force.
        startup: the :class:`~nvc_pin.systems.biped.startup.StartupChoice` of the first control step
            (``params.startup == "predict"``), else ``None``.
    """

    def __init__(self, params: BipedParams | None = None):
        self.params = p = params or BipedParams()
        self.robot = biped.make_robot(u_max=p.u_max)
        #: the stance of the controller's model (``params.resolved_stance()``)
        self.stance = p.resolved_stance()
        model = biped.make_hybrid_discretization(self.robot, p.ts, backend=p.backend, backward=p.backward_steps,
                                                 stance=self.stance)
        self.problem = biped.make_problem(self.robot, horizon=p.horizon, dt=p.ts, discretization=model)
        self.controller = self.make_controller()
        self.plant = self._make_plant()
        self._guard = model.system.guard
        self.startup: StartupChoice | None = None

    def make_controller(self) -> NVC:
        """A fresh NVC on the controller's problem with :attr:`params`' settings (``params.nvc``; the
        robot's limits, ``+-params.u_max``)."""
        return NVC(self.problem, self.params.nvc)

    def _make_plant(self):
        p = self.params
        scale = {"torso": p.torso_mass_scale} if p.torso_mass_scale != 1.0 else None
        if p.plant == "mujoco":
            from ...sim.plants.mujoco_biped import MujocoBipedPlant

            return MujocoBipedPlant(biped.URDF_PATH, self.robot, p.ts, timestep=p.mujoco_timestep,
                                    contact=p.contact, scale_mass=scale, backward=p.backward_steps)
        robot = self.robot
        if scale:
            from ...sim.plants.model import scaled_model

            robot = dataclasses.replace(robot, model=scaled_model(robot.model, scale))
        disc = biped.make_hybrid_discretization(robot, p.ts, scheme=p.plant_scheme, substeps=p.plant_substeps,
                                         backend=p.backend, backward=p.backward_steps)
        return HybridPlant(disc, record={"torso_mass_scale": p.torso_mass_scale})

    def plant_record(self) -> dict:
        """What the loop drives: the plant's kind and settings (MuJoCo: its contact record too)."""
        if self.params.plant == "mujoco":
            return {**self.plant.describe(), **self.plant.contact_record()}
        return self.plant.describe()

    def snapshot(self, x: np.ndarray) -> dict:
        """What a replay needs: the state and the controller's plan (hybrid plant only)."""
        c = self.controller
        return {"x": x.copy(), "plan": c.plan.copy(), "started": c.started}

    def restore(self, snap: dict) -> np.ndarray:
        """Put the controller back as :meth:`snapshot` saw it; returns the state."""
        c = self.controller
        c.plan = snap["plan"].copy()
        c.started = snap["started"]
        return snap["x"].copy()

    def push(self, force_x: float, held: bool = True):
        """The external force of a horizontal push ``force_x`` [N] on the torso's mass point
        (:func:`torso_push`), for :func:`~nvc_pin.sim.closed_loop.simulate`'s ``external_force``:
        ``held`` (default) gives ``J(x)^T F`` at the start of each period, held over it as the
        motor torques are (the compiled plant step takes it); ``held=False`` a function of ``q``
        evaluated with the dynamics (the Python path).

        Raises:
            InvalidParameter: a push on the MuJoCo plant.
        """
        if self.params.plant != "hybrid":
            raise InvalidParameter("plant", self.params.plant, "'hybrid' for pushes")
        F = float(force_x)
        if held:
            return lambda x: torso_push(x[:5], F)
        return lambda x: (lambda q: torso_push(q, F))

    @staticmethod
    def fall_reason(x: np.ndarray) -> str | None:
        """:func:`~nvc_pin.systems.biped.startup.fall_reason`."""
        return fall_reason(x)

    def warm_start(self, x: np.ndarray, iterations: int) -> int:
        """Improve the plan at ``x`` with up to ``iterations`` Algorithm I iterations before the
        first control step; returns how many decreased the cost (stops at the first that does not)."""
        c = self.controller
        x0 = self.problem.check_x0(x)
        accepted = 0
        for _ in range(iterations):
            U, info = c.improve(x0, c.plan.copy())
            if not info.accepted:
                break
            c.plan = np.clip(U, c.u_min, c.u_max)
            accepted += 1
        return accepted

    def choose_startup(self, x: np.ndarray) -> StartupChoice:
        """Kick the first plan as :func:`~nvc_pin.systems.biped.startup.choose_kick` predicts (the robot held at
        ``x``); with :attr:`BipedParams.backward_steps` the backward-step kicks are candidates too."""
        p = self.params
        kicks = DEFAULT_KICKS + BACKWARD_KICKS if p.backward_steps else DEFAULT_KICKS
        choice = choose_kick(self.make_controller, self.robot, x, p.ts, p.u_max, kicks,
                             seconds=p.startup_predict, touchdowns=p.startup_touchdowns, backend=p.backend,
                             scheme=p.startup_scheme, substeps=p.startup_substeps,
                             backward=p.backward_steps, stance=self.stance)
        c = self.controller
        c.plan = choice.kick.apply(c.plan, p.ts, p.u_max)
        self.startup = choice
        return choice

    def stance_toe_x(self, x: np.ndarray) -> float:
        """The stance toe's horizontal position [m] at ``x``."""
        return float(self._guard.feet(x[:5])[1][0])

    def run(self, x0: np.ndarray, duration: float, stop=None, **options) -> SimulationResult:
        """:func:`~nvc_pin.sim.closed_loop.simulate` of :class:`StartingController` on :attr:`plant`
        from ``x0`` for ``duration`` [s]; a fall (:meth:`fall_reason`) ends the run, as does
        ``stop(t, x)`` when given; ``options`` go to ``simulate`` (``disturbance``,
        ``external_force``, ``start_time``, ``progress``)."""

        def ends(t: float, x: np.ndarray) -> str | None:
            why = fall_reason(x)
            return why if why is not None or stop is None else stop(t, x)

        return simulate(StartingController(self), x0, duration, plant=self.plant, stop=ends, **options)


class StartingController:
    """The loop's NVC, with the start-up of :attr:`BipedParams.startup` (a kicked first plan) and
    :attr:`BipedParams.start_iterations` done at the first call; afterwards the NVC itself."""

    def __init__(self, loop: BipedLoop):
        self.loop = loop
        self.nvc = loop.controller

    @property
    def problem(self):
        return self.nvc.problem

    @property
    def dt(self) -> float:
        return self.nvc.dt

    @property
    def name(self) -> str:
        return self.nvc.name

    @property
    def last_info(self):
        return self.nvc.last_info

    def between_updates(self, samples: int = 1, delay: int = 0):
        """The NVC's torque law between updates (:meth:`~nvc_pin.control.NVC.between_updates`)."""
        return self.nvc.between_updates(samples, delay)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        if not self.nvc.started:
            p = self.loop.params
            if p.startup == "predict":
                self.loop.choose_startup(x)
            if p.start_iterations:
                self.loop.warm_start(x, p.start_iterations)
        return self.nvc(t, x)
