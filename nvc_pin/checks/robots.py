"""What :func:`~nvc_pin.checks.check_derivatives` is pointed at: a :class:`~nvc_pin.model.robot.Robot`,
a URDF file, or a name (nvc_pin's own robots, ``biped``, or an example-robot-data robot).

Robots are loaded with every joint driven (a floating base's six coordinates are not). A robot
whose only joint is its floating base (a drone such as example-robot-data's ``hector``) is loaded
with its base fully actuated, ``B = I`` (6 x 6), so that there is a ``u`` to differentiate in.

A model with a motion that moves no mass (a joint whose links are all massless and without
inertia, as the fingers of example-robot-data's ``romeo``, or the cart-pole's slider under a free
flyer on its massless world link) has a singular mass matrix: its forward dynamics, and so every
derivative here, are undefined. :func:`load_target` refuses it with a
:class:`~nvc_pin.exceptions.URDFError` that names those joints.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidParameter, RobotNotFound, URDFError
from ..model.catalogue import EXAMPLE_ROBOTS, arm_structure, bundled_robot_names, example_robot_urdf, project_urdf
from ..model.manifold import StateManifold
from ..model.robot import Robot
from .names import velocity_names

#: the names of the three-link biped (its hybrid rows are checked too)
BIPED_NAMES = ("biped", "biped3link")
#: the mass matrix is singular when its smallest eigenvalue is below this fraction of its largest
MASSLESS = 1e-12


class Target(NamedTuple):
    """A loaded robot and whether it is the project's hybrid biped."""

    robot: Robot
    hybrid: bool


def known_names() -> list[str]:
    """Every name the checker accepts."""
    return sorted(set(bundled_robot_names()) | set(BIPED_NAMES) | set(EXAMPLE_ROBOTS))


def load_target(spec: object, floating_base: bool | None = None) -> Target:
    """The robot ``spec`` names (see the module).

    Args:
        spec: a :class:`~nvc_pin.model.robot.Robot`, a URDF path, or a name of :func:`known_names`.
        floating_base: add a free flyer (URDF files, names); ``None``: the catalogue's choice for an
            example-robot-data name, a fixed base otherwise. Must be ``None`` for a ``Robot``.

    Raises:
        RobotNotFound: an unknown name (the message lists the valid ones); URDFError: a bad file, or
        a joint that moves no mass (:func:`check_masses`); InvalidParameter: ``floating_base`` with a
        ``Robot`` or the biped, or a ``spec`` of another type.
    """
    target = _load(spec, floating_base)
    check_masses(target.robot)
    return target


def check_masses(robot: Robot) -> None:
    """Raise :class:`~nvc_pin.exceptions.URDFError` when the mass matrix [kg, kg m^2] is singular at
    two random configurations (its smallest eigenvalue below :data:`MASSLESS` of its largest): some
    motion moves no mass, a joint whose links are all massless or two coordinates that duplicate
    each other under a massless link. The message names the joints of that motion."""
    model = robot.model
    data = model.createData()
    names = velocity_names(robot)
    rng = np.random.default_rng(0)
    null = []
    for _ in range(2):
        q = StateManifold(robot).random_state(rng)[: robot.nq]
        M = pin.crba(model, data, q)
        eig, vec = np.linalg.eigh(0.5 * (M + M.T))
        if eig[0] > MASSLESS * eig[-1]:
            return
        weak = eig <= MASSLESS * eig[-1]
        null.append(np.abs(vec[:, weak]).max(axis=1) > 0.1)
    joints = sorted({n.split("[")[0] for n, m in zip(names, null[0] | null[1]) if m})
    raise URDFError(
        robot.urdf_path or robot.name,
        f"the mass matrix is singular: a motion of joints {', '.join(joints)} moves no mass (massless "
        "links, or coordinates that duplicate each other under a massless link), so the forward dynamics "
        "are undefined; give those links a mass and inertia, or make the joints fixed",
    )


def _load(spec: object, floating_base: bool | None) -> Target:
    """:func:`load_target` without the mass check."""
    if isinstance(spec, Robot):
        if floating_base is not None:
            raise InvalidParameter("floating_base", floating_base, "None with a Robot (its model is already built)")
        return Target(spec, _is_biped(spec))
    if not isinstance(spec, (str, os.PathLike)):
        raise InvalidParameter("robot", spec, "a Robot, a URDF file path or a robot name")
    text = os.fspath(spec)
    if text in BIPED_NAMES:
        if floating_base:
            raise InvalidParameter("floating_base", floating_base, "False or None for the biped (its base is planar)")
        from ..systems.biped import model as biped

        return Target(biped.make_robot(), True)
    if os.path.isfile(text):
        return Target(_from_file(text, bool(floating_base), None, None), False)
    if text in bundled_robot_names():
        return Target(_from_file(project_urdf(text), bool(floating_base), None, None), False)
    if text in EXAMPLE_ROBOTS:
        path, package_dir, default = example_robot_urdf(text)
        ff = default if floating_base is None else bool(floating_base)
        return Target(_from_file(path, ff, package_dir, text), False)
    raise RobotNotFound(text, known_names() + ["<a URDF file path>"])


def _from_file(path: str, floating: bool, package_dir: str | None, name: str | None) -> Robot:
    """A URDF file with every joint driven, or a base-only model with ``B = I``."""
    kwargs = dict(
        floating_base=floating, load_visuals=False, name=name, package_dirs=[package_dir] if package_dir else None
    )
    if floating and not arm_structure(path).types:
        return Robot.from_urdf(path, actuation=np.eye(6), **kwargs)
    return Robot.from_urdf(path, **kwargs)


def _is_biped(robot: Robot) -> bool:
    """Whether ``robot`` was loaded from the project's biped URDF."""
    from ..systems.biped import model as biped

    path = robot.urdf_path
    return bool(path) and os.path.isfile(path) and os.path.samefile(path, biped.URDF_PATH) and robot.nu == 2
