"""Plants by name, and :class:`PlantSpec`: a picklable recipe of the plant and of the sensing.

Plant kinds (:data:`PLANT_KINDS`):

* ``"model"``: the controller's own discretization (no mismatch); :func:`make_plant` returns
  ``None``, which :func:`~nvc_pin.sim.closed_loop.simulate` reads as ``problem.discretization``.
* ``"rk4"``: :class:`~nvc_pin.sim.plants.ModelPlant`, classical RK4 on Pinocchio's model with
  ``substeps`` steps per control period.
* ``"mujoco"``: :class:`~nvc_pin.sim.plants.MujocoPlant` on the robot's URDF.

A :class:`PlantSpec` adds the measurement noise, the actuation delay and the torque rate of
:func:`~nvc_pin.sim.closed_loop.simulate`; experiments send it to their workers, which build the plant
inside each trial (:meth:`PlantSpec.build`).

With a torque rate ``r`` [Hz] the plant's steps must give ``ts r`` torque samples per period of ``ts``.
An ``"rk4"`` spec with ``substeps=None`` picks them: the smallest multiple of ``ts r`` that is at
least :data:`DEFAULT_SUBSTEPS` (``ts = 10 ms`` at 1 kHz: 10 substeps; ``5 ms``: 5; ``20 ms``: 20).
Given substeps that the rate does not divide are refused. MuJoCo steps ``timestep = 1 ms``: rates
dividing 1 kHz.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from ...exceptions import InvalidParameter
from ...model.robot import Robot
from ...validation import check_count, positive_float
from ..sensing import check_delay, check_noise, check_seed, sensing_record
from .base import Plant
from .model import ModelPlant
from .mujoco import MujocoPlant
from .torque import torque_samples

#: The plant kinds :func:`make_plant` builds.
PLANT_KINDS = ("model", "rk4", "mujoco")
#: RK4 steps per control period of an ``"rk4"`` plant unless told (and without a torque rate).
DEFAULT_SUBSTEPS = 5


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
        substeps: ``"rk4"``: RK4 steps per control period; ``None``: :data:`DEFAULT_SUBSTEPS`, or with a
            torque rate the smallest multiple of ``ts * torque_rate`` at least that (see the module).
        scale_mass: ``((link, factor), ...)`` (a mapping is accepted and stored as pairs).
        damping: ``((joint, d), ...)`` [N s/m or N m s/rad].
        noise: tangent-space standard deviations of the measurement noise (a scalar or
            ``2 nv`` numbers), or ``None``; see :func:`~nvc_pin.sim.closed_loop.simulate`.
        noise_seed: seed of the noise (an int, or a tuple of ints: see :meth:`for_trial`).
        delay: actuation delay [control periods].
        torque_rate: ``None`` (zero-order hold over each period) or torques per second [Hz] from the
            controller's law between updates (:func:`~nvc_pin.sim.closed_loop.simulate`); not with ``"model"``.

    Raises:
        InvalidParameter: an unknown ``kind``, parameter changes of ``"model"``, a ``substeps`` /
            ``delay`` / ``noise_seed`` that is not an integer in range, or a torque rate that is not a
            finite number > 0 or asked of ``"model"``. Names, factors, sigmas and whether the plant's
            steps give the rate are checked when the plant is built (:meth:`build`, :meth:`record`).
    """

    kind: str = "rk4"
    substeps: int | None = DEFAULT_SUBSTEPS
    scale_mass: tuple[tuple[str, float], ...] = ()
    damping: tuple[tuple[str, float], ...] = ()
    noise: float | tuple[float, ...] | None = None
    noise_seed: int | tuple[int, ...] = 0
    delay: int = 0
    torque_rate: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise InvalidParameter("plant", self.kind, f"one of {', '.join(PLANT_KINDS)}")
        if self.torque_rate is not None:
            object.__setattr__(self, "torque_rate", positive_float(self.torque_rate, "torque_rate"))
            if self.kind == "model":
                raise InvalidParameter("torque_rate", self.torque_rate, "None with plant 'model' (the controller's "
                                       "own model steps once per period); 'rk4' or 'mujoco' for a torque rate")
        if self.substeps is not None or self.torque_rate is None:
            substeps = DEFAULT_SUBSTEPS if self.substeps is None else self.substeps
            object.__setattr__(self, "substeps", check_count("substeps", substeps, 1))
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

    def substeps_for(self, ts: float) -> int:
        """The ``"rk4"`` plant's steps per control period ``ts`` [s] (see :attr:`substeps`).

        Raises:
            InvalidParameter: given substeps that the torque rate does not divide (the valid rates listed).
        """
        if self.torque_rate is None:
            return self.substeps
        samples = ts * self.torque_rate
        if self.substeps is None:
            per = max(1, round(samples))
            return per * math.ceil(DEFAULT_SUBSTEPS / per)
        torque_samples(self.torque_rate, ts, self.substeps, f"rk4 plant with {self.substeps} substeps")
        return self.substeps

    def build(self, robot: Robot, ts: float, urdf_path: str | os.PathLike | None = None) -> Plant | None:
        """The plant (:func:`make_plant`); ``None`` for ``"model"``.

        Raises:
            InvalidParameter: as :func:`make_plant`, or a torque rate the plant's steps do not give.
        """
        substeps = self.substeps_for(ts) if self.kind == "rk4" else DEFAULT_SUBSTEPS
        plant = make_plant(self.kind, robot, ts, urdf_path=urdf_path, substeps=substeps,
                           scale_mass=dict(self.scale_mass) or None, damping=dict(self.damping) or None)
        if plant is not None and self.torque_rate is not None:
            plant.torque_samples(self.torque_rate)  # type: ignore[attr-defined]
        return plant

    def sim_options(self) -> dict:
        """The keyword arguments ``noise``, ``noise_seed``, ``delay`` of :func:`~nvc_pin.sim.closed_loop.simulate`,
        and ``torque_rate`` when one is set."""
        options = {"noise": self.noise, "noise_seed": self.noise_seed, "delay": self.delay}
        if self.torque_rate is not None:
            options["torque_rate"] = self.torque_rate
        return options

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
        rate = {} if self.torque_rate is None else {"torque_rate": self.torque_rate}
        return {"kind": self.kind, **described, **rate, **sensing_record(check_noise(self.noise, robot),
                                                                         self.noise_seed, self.delay)}
