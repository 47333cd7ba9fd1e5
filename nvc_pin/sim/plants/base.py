"""The plant interface and the parameter changes that every plant accepts.

A plant is the simulated robot that a closed loop drives: it maps the state ``x = (q, v)``
(Pinocchio's layout, size ``nq + nv``) and a control ``u`` (``nu``,) held constant over one
control period ``ts`` (zero-order hold) to the state one period later. A plant may keep an
internal state (a physics engine's data); :meth:`Plant.reset` sets it.

Parameter changes, the same for every plant:

* ``scale_mass = {link: factor}``: the mass and the rotational inertia (about the link's
  centre of mass) of a URDF link multiplied by ``factor > 0``; the centre of mass stays.
* ``damping = {joint: d}`` or a scalar ``d``: a viscous generalized force ``-d v`` on each
  degree of freedom of the joint [N s/m or N m s/rad], ``d >= 0``. A scalar applies to every
  joint except a free-flyer (a floating base is damped only when named).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from ...exceptions import InvalidParameter, JointNotFound, LinkNotFound
from ...model.robot import Robot
from ...validation import positive_float


@runtime_checkable
class Plant(Protocol):
    """What a closed loop drives: ``x[k+1] = plant.step(x[k], u[k])`` every ``ts`` seconds.

    Attributes:
        ts: control period [s]; ``u`` is held constant over it.
        name: a short label (``"model"``, ``"mujoco"``).
    """

    ts: float
    name: str

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state (nq+nv,) one control period after ``x`` (nq+nv,) under the constant ``u`` (nu,)."""
        ...

    def reset(self, x0: npt.ArrayLike) -> None:
        """Set the internal state to ``x0`` (nq+nv,); a plant without one only validates ``x0``."""
        ...

    def describe(self) -> dict:
        """A JSON-serialisable record: the plant's kind, integrator, steps and parameter changes."""
        ...


@runtime_checkable
class ContactPlant(Plant, Protocol):
    """A plant with feet on the ground: it also reports the touchdowns and the stance force of
    its last :meth:`~Plant.step` (:func:`~nvc_pin.sim.closed_loop.simulate` records both)."""

    def touchdowns(self) -> list[float]:
        """Times [s] into the last control period at which a swing foot touched down."""
        ...

    def stance_force(self) -> np.ndarray:
        """The ground's force (3,) [N] on the stance foot in the last control period (world frame)."""
        ...


@runtime_checkable
class ForcedPlant(Plant, Protocol):
    """A plant that takes an external generalized force besides the controls (a push)."""

    def set_external_force(self, tau) -> None:
        """A generalized force (nv,) [N, N m] added to ``B u`` over the next steps, held constant
        (an array), or a function of the configuration ``q`` evaluated at every evaluation of the
        dynamics; ``None`` removes it."""
        ...


def mass_scales(scale_mass: Mapping[str, float] | None, links: Iterable[str]) -> dict[str, float]:
    """Validated ``{link: factor}``: known link names, finite factors ``> 0``.

    Args:
        scale_mass: the requested factors, or ``None`` (no change).
        links: the valid link names.

    Raises:
        LinkNotFound: a name that is not a link (the message lists the valid ones).
        InvalidParameter: a factor that is not a finite number ``> 0``.
    """
    if scale_mass is None:
        return {}
    if not isinstance(scale_mass, Mapping):
        raise InvalidParameter("scale_mass", scale_mass, "a mapping {link name: factor > 0} or None")
    valid = list(links)
    out = {}
    for link, factor in scale_mass.items():
        if link not in valid:
            raise LinkNotFound(link, valid)
        out[link] = positive_float(factor, f"scale_mass[{link!r}]")
    return out


def damping_per_dof(robot: Robot, damping: Mapping[str, float] | float | None) -> np.ndarray:
    """Viscous coefficients ``d`` (nv,) in Pinocchio's velocity order [N s/m or N m s/rad].

    Args:
        robot: the robot whose joints are named.
        damping: ``{joint: d}``, a scalar for every joint but a free-flyer, or ``None`` (zeros).

    Raises:
        JointNotFound: a name that is not a joint of ``robot`` (the message lists the valid ones).
        InvalidParameter: a coefficient that is not a finite number ``>= 0``.
    """
    model = robot.model
    d = np.zeros(model.nv)
    if damping is None:
        return d
    if isinstance(damping, Mapping):
        items = list(damping.items())
        for name, _ in items:
            if not model.existJointName(name):
                raise JointNotFound(name, robot.joint_names)
    else:
        value = positive_float(damping, "damping", allow_zero=True)
        items = [(n, value) for n, j in zip(robot.joint_names, list(model.joints)[1:])
                 if j.shortname() != "JointModelFreeFlyer"]
    for name, value in items:
        joint = model.joints[model.getJointId(name)]
        d[joint.idx_v : joint.idx_v + joint.nv] = positive_float(value, f"damping[{name!r}]", allow_zero=True)
    return d


def parameter_record(scales: Mapping[str, float], damping: np.ndarray, robot: Robot) -> dict:
    """The parameter changes of a plant for :meth:`Plant.describe`: nonzero damping by joint."""
    model = robot.model
    per_joint = {}
    for name, joint in zip(robot.joint_names, list(model.joints)[1:]):
        block = damping[joint.idx_v : joint.idx_v + joint.nv]
        if np.any(block):
            per_joint[name] = float(block[0]) if block.size == 1 or np.all(block == block[0]) else block.tolist()
    return {"scale_mass": dict(scales), "damping": per_joint}
