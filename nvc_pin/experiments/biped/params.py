"""Settings of the biped's closed loop: Table II's controller and the plant (:class:`BipedParams`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ...exceptions import InvalidParameter
from ...sim.plants.mujoco_biped import FootContact

__all__ = ["PLANTS", "STARTUPS", "BipedParams"]

#: the plants :class:`~nvc_pin.experiments.biped.loop.BipedLoop` drives
PLANTS = ("hybrid", "mujoco")
STARTUPS = ("none", "predict")


@dataclass
class BipedParams:
    """Controller and plant settings (Table II unless stated).

    Attributes:
        horizon: ``T`` [s] (Table II: 1.0). ``0.7`` gives a more robust gait on these plants
            (longer walks without a fall, MuJoCo with a changed torso; figures in
            ``docs/results/biped_*.json``).
        ts: control period = model step [s].
        gamma: ``alpha_d = -gamma J`` [1/s]; R: NVC metric; k: backtracking factor.
        max_backtracks: line-search reductions.
        iterations: Algorithm I iterations per control step (default 3; the paper's loop: 1).
            More iterations take the plan further at each state the plant reports: with one, the
            walk falls within 20 minutes on the hybrid plant and within 60 s on MuJoCo with the
            torso mass x0.9 or x1.1; with three it walks all of them (figures in
            ``docs/results/``). Each iteration costs a derivative sweep and a line search.
        step_memory: start each line search one step above the last accepted ``beta``
            (:class:`~nvc_pin.control.nvc.NVC` option; ``False`` is Algorithm I).
        plant: ``"hybrid"`` (the hybrid model by ``plant_scheme`` on ``plant_substeps`` substeps)
            or ``"mujoco"`` (:class:`~nvc_pin.sim.plants.mujoco_biped.MujocoBipedPlant`).
        plant_scheme, plant_substeps: the hybrid plant's integrator.
        torso_mass_scale: the plant's torso mass and rotational inertia multiplied (the
            controller's model keeps Table II's robot).
        mujoco_timestep: MuJoCo's step [s]; contact: MuJoCo's feet and ground.
        u_max: motor limit [N m].
        native: the compiled hybrid loops (controller's model and plant) when they build;
            ``False`` is the pure-Python path (same numbers to rounding, slower).
        start_iterations: extra Algorithm I iterations on the plan at the initial state,
            before the first control step (0 = none, the paper's loop).
        startup: ``"none"`` (the paper's loop) or ``"predict"``: the first plan gets the kick
            that :func:`~nvc_pin.systems.biped.startup.choose_kick` predicts to walk (no kick when the
            paper's loop is predicted to walk).
        backward_steps: the touchdown guard (controller's model, hybrid plant and start-up
            predictions) also counts a backward step, the swing foot landing behind the stance
            foot while moving backward (:class:`~nvc_pin.dynamics.hybrid.guard.FootGuard`): a start that
            falls backward can catch itself. Hybrid plant only.
        startup_predict: longest start-up prediction [s]; startup_touchdowns: the steps a
            prediction must make to count as walking; startup_scheme, startup_substeps: how the
            prediction integrates the controller's hybrid model (default RK4 on 2 substeps, as the
            hybrid plant does: the prediction then tells how the plant starts, which the
            controller's Euler step at ``ts`` did not. On the nominal hybrid plant it is an exact
            replay of the plant's first seconds, an idealisation; the stance-rate margin of
            :func:`~nvc_pin.systems.biped.startup.choose_kick` keeps the choice from relying on it).
    """

    horizon: float = 1.0
    ts: float = 0.01
    gamma: float = 0.1
    R: float = 0.1
    k: float = 0.5
    max_backtracks: int = 12
    iterations: int = 3
    step_memory: bool = False
    plant: Literal["hybrid", "mujoco"] = "hybrid"
    plant_scheme: Literal["rk4", "euler"] = "rk4"
    plant_substeps: int = 2
    torso_mass_scale: float = 1.0
    mujoco_timestep: float = 0.0005
    contact: FootContact = field(default_factory=FootContact)
    u_max: float = 30.0
    native: bool = True
    start_iterations: int = 0
    startup: Literal["none", "predict"] = "none"
    startup_predict: float = 5.0
    startup_touchdowns: int = 4
    startup_scheme: Literal["rk4", "euler"] = "rk4"
    startup_substeps: int = 2
    backward_steps: bool = False

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise InvalidParameter("plant", self.plant, f"one of {', '.join(PLANTS)}")
        if self.startup not in STARTUPS:
            raise InvalidParameter("startup", self.startup, f"one of {', '.join(STARTUPS)}")
        if isinstance(self.iterations, bool) or int(self.iterations) != self.iterations or self.iterations < 1:
            raise InvalidParameter("iterations", self.iterations, "an integer >= 1")
        if not (np.isfinite(self.torso_mass_scale) and self.torso_mass_scale > 0):
            raise InvalidParameter("torso_mass_scale", self.torso_mass_scale, "a finite factor > 0")
        if self.backward_steps and self.plant != "hybrid":
            raise InvalidParameter("backward_steps", self.backward_steps, "False on the MuJoCo plant (hybrid only)")

    def record(self) -> dict:
        """JSON-ready copy of the settings."""
        return dataclasses.asdict(self)
