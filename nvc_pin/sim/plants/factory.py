"""Plants by name, and :class:`PlantSpec`: a picklable recipe of the plant and of the sensing.

Plant kinds (:data:`PLANT_KINDS`):

* ``"model"``: the controller's own discretization (no mismatch); :func:`make_plant` returns
  ``None``, which :func:`~nvc_pin.sim.closed_loop.simulate` reads as ``problem.discretization``.
* ``"rk4"``: :class:`~nvc_pin.sim.plants.ModelPlant`, classical RK4 on Pinocchio's model with
  ``substeps`` steps per control period.
* ``"mujoco"``: :class:`~nvc_pin.sim.plants.MujocoPlant` on the robot's URDF.

A :class:`PlantSpec` adds the measurement noise and the actuation delay of
:func:`~nvc_pin.sim.closed_loop.simulate`; experiments send it to their workers, which build the plant
inside each trial (:meth:`PlantSpec.build`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from ...exceptions import InvalidParameter
from ...model.robot import Robot
from ...validation import check_count
from ..sensing import check_delay, check_noise, check_seed, sensing_record
from .base import Plant
from .model import ModelPlant
from .mujoco import MujocoPlant

#: The plant kinds :func:`make_plant` builds.
PLANT_KINDS = ("model", "rk4", "mujoco")


def _no_changes_of_the_model(scale_mass, damping) -> None:
    """Raise :class:`InvalidParameter` when parameter changes are asked of the ``"model"`` plant."""
    if isinstance(damping, (Mapping, tuple, list)):
        damped = bool(damping)
    else:
        damped = damping is not None and damping != 0
    if scale_mass or damped:
        raise InvalidParameter("plant", "model", "'rk4' or 'mujoco' with scale_mass or damping (the controller's "
                                                 "own model takes no parameter change)")


def make_plant(kind: str, robot: Robot, ts: float, *, urdf_path: str | os.PathLike | None = None,
               substeps: int = 5, scale_mass: Mapping[str, float] | None = None,
               damping: Mapping[str, float] | float | None = None, timestep: float = 0.001) -> Plant | None:
    """The plant of kind ``kind`` for ``robot`` with control period ``ts``.

    Args:
        kind: ``"model"``, ``"rk4"`` or ``"mujoco"`` (see the module's notes).
        robot: the robot the controller drives (never modified).
        ts: control period [s].
        urdf_path: ``"mujoco"`` only: the URDF MuJoCo loads; default ``robot.urdf_path``.
        substeps: ``"rk4"`` only: RK4 steps per control period (step ``ts / substeps``).
        scale_mass: ``{link: factor > 0}``: a link's mass and rotational inertia multiplied.
        damping: ``{joint: d}`` or a scalar: a viscous force ``-d v`` [N s/m or N m s/rad].
        timestep: ``"mujoco"`` only: MuJoCo's step [s]; ``ts`` must be a whole multiple of it.

    Returns:
        The plant, or ``None`` for ``"model"`` (the controller's own discretization).

    Raises:
        InvalidParameter: an unknown ``kind`` (the message lists the valid ones), parameter
            changes asked of ``"model"``, a robot without a URDF file for ``"mujoco"``, or a
            step, factor or coefficient out of range.
        LinkNotFound, JointNotFound: an unknown name (the message lists the valid ones).
        MissingDependency: ``"mujoco"`` without ``mujoco`` installed.
    """
    if kind not in PLANT_KINDS:
        raise InvalidParameter("plant", kind, f"one of {', '.join(PLANT_KINDS)}")
    if kind == "model":
        _no_changes_of_the_model(scale_mass, damping)
        return None
    if kind == "rk4":
        return ModelPlant(robot, ts, scheme="rk4", substeps=substeps, scale_mass=scale_mass, damping=damping)
    path = urdf_path if urdf_path is not None else robot.urdf_path
    if path is None:
        raise InvalidParameter("urdf_path", None, f"the URDF file of robot {robot.name!r} (it was built from a "
                                                  "string, so robot.urdf_path is None)")
    return MujocoPlant(path, robot, ts, timestep=timestep, scale_mass=scale_mass, damping=damping)


def own_model_record(discretization, ts: float) -> dict:
    """:meth:`Plant.describe` of the controller's own discretization as the plant (``kind="model"``).

    Args:
        discretization: the problem's discretization (one step per control period).
        ts: control period [s].
    """
    return {"plant": "model", "robot": discretization.robot.name, "scheme": discretization.name, "substeps": 1,
            "dt": float(discretization.dt), "ts": float(ts), "scale_mass": {}, "damping": {},
            "controller_model": True}


def _parse_pairs(pairs: Iterable[str] | None, option: str, what: str, example: str) -> dict[str, float]:
    """``["NAME=NUMBER", ...]`` -> ``{NAME: NUMBER}``: finite numbers, each name once."""
    out: dict[str, float] = {}
    for pair in pairs or []:
        name, sep, text = str(pair).partition("=")
        name = name.strip()
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name or not math.isfinite(value):
            raise InvalidParameter(option, pair, f"{what}=NUMBER, e.g. {example}")
        if name in out:
            raise InvalidParameter(option, pair, f"each {what.lower()} once (given {name!r} twice)")
        out[name] = value
    return out


def parse_mass_scale(pairs: Iterable[str] | None) -> dict[str, float]:
    """``["pole=1.2", "cart=0.9"]`` -> ``{"pole": 1.2, "cart": 0.9}`` (``--plant-mass-scale``).

    The names and ranges are checked by the plant (:func:`~nvc_pin.sim.plants.base.mass_scales`).

    Raises:
        InvalidParameter: an entry that is not ``LINK=NUMBER`` (finite), or a link given twice.
    """
    return _parse_pairs(pairs, "--plant-mass-scale", "LINK", "pole=1.2")


def parse_damping(pairs: Iterable[str] | None) -> dict[str, float]:
    """``["hinge=0.05"]`` -> ``{"hinge": 0.05}`` [N s/m or N m s/rad] (``--plant-damping``).

    Raises:
        InvalidParameter: an entry that is not ``JOINT=NUMBER`` (finite), or a joint given twice.
    """
    return _parse_pairs(pairs, "--plant-damping", "JOINT", "hinge=0.05")


def _pairs(value, name: str) -> tuple[tuple[str, float], ...]:
    if value is None:
        return ()
    items = value.items() if isinstance(value, Mapping) else value
    try:
        return tuple((str(k), float(v)) for k, v in items)
    except (TypeError, ValueError):
        raise InvalidParameter(name, value, "a mapping {name: number} or pairs ((name, number), ...)") from None


@dataclass(frozen=True)
class PlantSpec:
    """What a closed loop runs on, as plain data (picklable, hashable): plant, noise, delay.

    Attributes:
        kind: one of :data:`PLANT_KINDS`.
        substeps: ``"rk4"``: RK4 steps per control period.
        scale_mass: ``((link, factor), ...)`` (a mapping is accepted and stored as pairs).
        damping: ``((joint, d), ...)`` [N s/m or N m s/rad].
        noise: tangent-space standard deviations of the measurement noise (a scalar or
            ``2 nv`` numbers), or ``None``; see :func:`~nvc_pin.sim.closed_loop.simulate`.
        noise_seed: seed of the noise (an int, or a tuple of ints: see :meth:`for_trial`).
        delay: actuation delay [control periods].

    Raises:
        InvalidParameter: an unknown ``kind``, parameter changes of ``"model"``, or a ``substeps`` /
            ``delay`` / ``noise_seed`` that is not an integer in range. Names, factors and sigmas are
            checked when the plant is built (:meth:`build`, :meth:`record`).
    """

    kind: str = "rk4"
    substeps: int = 5
    scale_mass: tuple[tuple[str, float], ...] = ()
    damping: tuple[tuple[str, float], ...] = ()
    noise: float | tuple[float, ...] | None = None
    noise_seed: int | tuple[int, ...] = 0
    delay: int = 0

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise InvalidParameter("plant", self.kind, f"one of {', '.join(PLANT_KINDS)}")
        object.__setattr__(self, "substeps", check_count("substeps", self.substeps, 1))
        object.__setattr__(self, "delay", check_delay(self.delay))
        object.__setattr__(self, "scale_mass", _pairs(self.scale_mass, "scale_mass"))
        object.__setattr__(self, "damping", _pairs(self.damping, "damping"))
        if self.kind == "model":
            _no_changes_of_the_model(self.scale_mass, self.damping)
        if self.noise is not None:
            try:
                noise = float(self.noise) if np.ndim(self.noise) == 0 else tuple(float(s) for s in np.ravel(self.noise))
            except (TypeError, ValueError):
                raise InvalidParameter("noise", self.noise, "a number or numbers (standard deviations)") from None
            object.__setattr__(self, "noise", noise)
        object.__setattr__(self, "noise_seed", check_seed(self.noise_seed))

    def build(self, robot: Robot, ts: float, urdf_path: str | os.PathLike | None = None) -> Plant | None:
        """The plant (:func:`make_plant`); ``None`` for ``"model"``."""
        return make_plant(self.kind, robot, ts, urdf_path=urdf_path, substeps=self.substeps,
                          scale_mass=dict(self.scale_mass) or None, damping=dict(self.damping) or None)

    def sim_options(self) -> dict:
        """The keyword arguments ``noise``, ``noise_seed``, ``delay`` of :func:`~nvc_pin.sim.closed_loop.simulate`."""
        return {"noise": self.noise, "noise_seed": self.noise_seed, "delay": self.delay}

    def for_trial(self, index: int) -> PlantSpec:
        """This spec with the noise seed ``(noise_seed, index)``: an independent noise stream per trial."""
        seed = self.noise_seed if isinstance(self.noise_seed, tuple) else (self.noise_seed,)
        return replace(self, noise_seed=(*seed, int(index)))

    def record(self, robot: Robot, ts: float, discretization=None) -> dict:
        """The JSON record of this spec: ``{"kind", **plant.describe(), "noise", "noise_seed", "delay"}``.

        Args:
            robot: the robot the plant is built for.
            ts: control period [s].
            discretization: ``"model"``: the controller's discretization it stands for
                (:func:`own_model_record`); without it only the kind is recorded.
        """
        plant = self.build(robot, ts)
        if plant is not None:
            described = plant.describe()
        elif discretization is not None:
            described = own_model_record(discretization, ts)
        else:
            described = {"plant": "model", "controller_model": True}
        return {"kind": self.kind, **described, **sensing_record(check_noise(self.noise, robot), self.noise_seed,
                                                                   self.delay)}
