"""Settings of the biped's closed loop: Table II's controller and the plant (:class:`BipedParams`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ...backends.choice import check_backend
from ...control.nvc_settings import NVCSettings
from ...exceptions import InvalidParameter
from ...sim.plants.mujoco_biped import FootContact
from ...systems.biped.model import STANCES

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
        nvc: NVC's settings (:class:`~nvc_pin.control.nvc_settings.NVCSettings`), default
            :meth:`NVCSettings.biped() <nvc_pin.control.nvc_settings.NVCSettings.biped>`: Table II's
            ``gamma = 0.1``, ``R = 0.1``, ``k = 0.5``, 12 halvings, and three Algorithm I iterations
            per control step (the paper's loop: 1; ``NVCSettings.biped(iterations=1)``). The limits
            are ``+-u_max``.
        plant: ``"hybrid"`` (the hybrid model by ``plant_scheme`` on ``plant_substeps`` substeps)
            or ``"mujoco"`` (:class:`~nvc_pin.sim.plants.mujoco_biped.MujocoBipedPlant`).
        plant_scheme, plant_substeps: the hybrid plant's integrator.
        torso_mass_scale: the plant's torso mass and rotational inertia multiplied (the
            controller's model keeps Table II's robot).
        mujoco_timestep: MuJoCo's step [s]; contact: MuJoCo's feet and ground.
        u_max: motor limit [N m].
        backend: the hybrid loops of the controller's model, the hybrid plant and the start-up
            predictions: ``"auto"`` the compiled ones where they built, ``"python"`` the Python path
            (same numbers to rounding, slower), ``"compiled"`` the compiled ones or
            :class:`~nvc_pin.exceptions.NativeUnavailable` when the loop is made. NVC's own update
            has ``nvc.backend``. (Older result files record ``"native": true`` for ``"auto"``,
            ``false`` for ``"python"``.)
        start_iterations: extra Algorithm I iterations on the plan at the initial state,
            before the first control step (0 = none, the paper's loop).
        startup: ``"none"`` (the paper's loop) or ``"predict"``: the first plan gets the kick
            that :func:`~nvc_pin.systems.biped.startup.choose_kick` predicts to walk (no kick when the
            paper's loop is predicted to walk).
        backward_steps: the touchdown guard (controller's model, hybrid plant and start-up
            predictions) also counts a backward step, the swing foot landing behind the stance
            foot while moving backward (:class:`~nvc_pin.dynamics.hybrid.guard.FootGuard`): a start that
            falls backward can catch itself; on the MuJoCo plant the swing foot then also collides
            once behind the stance foot and moving backward.
        stance: how the controller's model (and its start-up predictions) computes the stance:
            ``"pinned"`` on the chain pinned at the stance toe
            (:class:`~nvc_pin.systems.biped.pinned.PinnedStance`, generated code in the compiled loops),
            or ``"contact"``, the contact solve ``pin.constraintDynamics`` (the same acceleration
            wherever the contact holds); ``"auto"`` (default): pinned where the compiled hybrid loops
            run, else the contact solve, whose pure-Python loop is the faster one there
            (:meth:`resolved_stance`). The hybrid plant always solves the contact.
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
    nvc: NVCSettings = field(default_factory=NVCSettings.biped)
    plant: Literal["hybrid", "mujoco"] = "hybrid"
    plant_scheme: Literal["rk4", "euler"] = "rk4"
    plant_substeps: int = 2
    torso_mass_scale: float = 1.0
    mujoco_timestep: float = 0.0005
    contact: FootContact = field(default_factory=FootContact)
    u_max: float = 30.0
    backend: Literal["auto", "python", "compiled"] = "auto"
    start_iterations: int = 0
    startup: Literal["none", "predict"] = "none"
    startup_predict: float = 5.0
    startup_touchdowns: int = 4
    startup_scheme: Literal["rk4", "euler"] = "rk4"
    startup_substeps: int = 2
    backward_steps: bool = False
    stance: Literal["auto", "contact", "pinned"] = "auto"

    def __post_init__(self) -> None:
        check_backend(self.backend, "BipedParams")
        if self.plant not in PLANTS:
            raise InvalidParameter("plant", self.plant, f"one of {', '.join(PLANTS)}")
        if self.stance not in ("auto", *STANCES):
            raise InvalidParameter("stance", self.stance, f"one of auto, {', '.join(STANCES)}")
        if self.startup not in STARTUPS:
            raise InvalidParameter("startup", self.startup, f"one of {', '.join(STARTUPS)}")
        if not isinstance(self.nvc, NVCSettings):
            raise InvalidParameter("nvc", self.nvc, "an NVCSettings (e.g. NVCSettings.biped(iterations=1))")
        if not (np.isfinite(self.torso_mass_scale) and self.torso_mass_scale > 0):
            raise InvalidParameter("torso_mass_scale", self.torso_mass_scale, "a finite factor > 0")

    def resolved_stance(self) -> str:
        """The stance the controller's model uses: :attr:`stance`, with ``"auto"`` resolved to
        ``"pinned"`` when the compiled hybrid loops load for :attr:`backend`, else ``"contact"``."""
        if self.stance != "auto":
            return self.stance
        if self.backend == "python":
            return "contact"
        from ...backends import native

        # no error here: with backend="compiled" the discretization says what did not load
        return "pinned" if native.load("hybrid_sweeps") is not None else "contact"

    def record(self) -> dict:
        """JSON-ready copy of the settings, NVC's under ``"nvc"`` (:meth:`NVCSettings.as_dict`)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "nvc"}
        d["contact"] = dataclasses.asdict(self.contact)
        d["nvc"] = self.nvc.as_dict()
        return d
