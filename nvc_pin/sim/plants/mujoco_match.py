"""MuJoCo's model of a URDF against the controller's Pinocchio model: the same robot, joint by joint.

Both models are put in the robot's neutral configuration and compared in the world frame, per
joint (by name), so that the two parsers' frame conventions do not matter:

* the joint's **axis** (unit vector): its rotation axis (revolute, continuous: MuJoCo's hinge) or
  its translation (prismatic: slide), from Pinocchio's joint Jacobian and MuJoCo's ``xaxis``; a
  flipped axis differs by 2 (the joint's *type* is checked by :class:`~.mujoco_state.StateMap`);
* its **anchor** [m] (the joint frame's origin, MuJoCo's ``xanchor``): a changed link length moves it;
* the **rigid group it moves** (MuJoCo's bodies welded to the joint's body, ``body_weldid``: the
  links Pinocchio fused into the joint's inertia through fixed joints): mass [kg], centre of mass
  [m] and rotational inertia about it [kg m^2] (world axes).

The robot's side is :func:`~.model.scaled_model` of the plant's ``scale_mass``: a plant's own mass
changes are intended and compared as such. Tolerances: :data:`RELATIVE` of the value (a URDF
rounded to 7 significant digits passes), :data:`LENGTH` [m] on positions and axes, and per body of
the group MuJoCo's lower bounds (``boundmass``, ``boundinertia``: a massless link weighs
``MIN_MASS`` in MuJoCo). Measured on the robots' own URDFs (cart-pole, biped, solo12, talos and
the 17 fixed-base arms of example-robot-data): anchors agree to 5e-16 m and axes to 3e-15; masses
exactly but for the bounded links (up to 1.1e-8 relative, UR5), centres of mass to 9e-10 m;
inertias to 2e-14 relative on links above the bounds and to 2.3e-5 relative (1e-9 kg m^2, so101) where
MuJoCo raised a principal inertia to its bound.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from ...exceptions import LinkNotFound, ModelMismatch
from ...model.robot import Robot
from .model import link_names, scaled_model

#: relative tolerance of masses and inertias
RELATIVE = 1e-6
#: tolerance of anchors and centres of mass [m] and of axes (unit vectors)
LENGTH = 1e-6
#: below this mass [kg] a group's centre of mass and inertia are not compared (a massless link)
MASSLESS = 1e-6

_VALID = (
    "the URDF the robot was built from (changes of mass go through the plant's scale_mass=, which this check "
    "applies to the robot's side; MuJoCo may raise a massless link to {bound:g} kg, {inertia:g} kg m^2)"
)


def check_same_robot(
    mj, mj_model, state_map, robot: Robot, source: str, scale_mass: Mapping[str, float], bounds: tuple[float, float]
) -> None:
    """Raise :class:`~nvc_pin.exceptions.ModelMismatch` unless MuJoCo's ``mj_model`` is ``robot`` with
    the links of ``scale_mass`` scaled (see the module notes).

    Args:
        mj: the ``mujoco`` module; mj_model: MuJoCo's compiled model of ``source``.
        state_map: the :class:`~.mujoco_state.StateMap` between the two (joint types already matched).
        robot: the controller's robot; source: the URDF MuJoCo loaded (for the message).
        scale_mass: the plant's ``{link: factor}``.
        bounds: MuJoCo's ``(boundmass [kg], boundinertia [kg m^2])``.

    Raises:
        ModelMismatch: the first joint whose anchor, axis, or moved mass, centre of mass or inertia differs.
        LinkNotFound: a link of ``scale_mass`` that the robot does not have.
    """
    links = link_names(robot.model)
    for link in scale_mass:
        if link not in links:  # a MuJoCo body of the file that the robot lacks
            raise LinkNotFound(link, links)
    model = scaled_model(robot.model, scale_mass)
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    d = mj.MjData(mj_model)
    d.qpos[:] = state_map.to_mujoco(np.concatenate([q, np.zeros(model.nv)]))[0]
    mj.mj_kinematics(mj_model, d)
    valid = _VALID.format(bound=bounds[0], inertia=bounds[1])
    for jid in range(1, model.njoints):
        name = model.names[jid]
        i = mj.mj_name2id(mj_model, mj.mjtObj.mjOBJ_JOINT, name)
        mismatch = _joint_mismatch(model, data, jid, mj_model, d, i) or _group_mismatch(
            model.inertias[jid], data.oMi[jid], mj_model, d, int(mj_model.jnt_bodyid[i]), bounds
        )
        if mismatch:
            raise ModelMismatch(source, name, *mismatch, valid)


def _joint_mismatch(model, data, jid, m, d, i) -> tuple[str, str, str] | None:
    """``(quantity, MuJoCo's, the robot's)`` of the first of anchor and axis that differ, else ``None``."""
    anchor_pin, anchor_mj = data.oMi[jid].translation, d.xanchor[i]
    if np.abs(anchor_pin - anchor_mj).max() > LENGTH:
        return "the anchor at the neutral configuration [m]", _vec(anchor_mj), _vec(anchor_pin)
    joint = model.joints[jid]
    if joint.nv != 1:  # a free-flyer: its frame is its body's
        return None
    column = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)[:, joint.idx_v]
    axis_pin = column[3:] if np.any(column[3:]) else column[:3]  # rotation axis, else translation
    if np.abs(axis_pin - d.xaxis[i]).max() > LENGTH:
        return "the axis in the world at the neutral configuration", _vec(d.xaxis[i]), _vec(axis_pin)
    return None


def _group_mismatch(inertia, oMi, m, d, body: int, bounds) -> tuple[str, str, str] | None:
    """``(quantity, MuJoCo's, the robot's)`` of the first of mass, centre of mass and inertia that
    differ between Pinocchio's joint inertia and MuJoCo's bodies welded to ``body``, else ``None``."""
    mass, com, rot, spread = _welded_inertia(m, d, np.flatnonzero(m.body_weldid == body))
    world = oMi.act(inertia)
    # what MuJoCo's bounds can add, were every body of the group raised to them
    n, bound_mass, bound_inertia = spread.size, bounds[0], bounds[1]
    if abs(mass - world.mass) > RELATIVE * max(mass, world.mass) + n * bound_mass:
        return "the mass it moves [kg]", f"{mass:.9g}", f"{world.mass:.9g}"
    if world.mass < MASSLESS:
        return None
    if np.abs(com - world.lever).max() > LENGTH + bound_mass * spread.sum() / world.mass:
        return "the centre of mass it moves [m]", _vec(com), _vec(world.lever)
    ref = world.inertia
    slack = RELATIVE * np.abs(ref).max() + n * 3 * bound_inertia + bound_mass * (spread**2).sum()
    if np.abs(rot - ref).max() > slack:
        return "the rotational inertia it moves, about its centre of mass [kg m^2]", _vec(rot), _vec(ref)
    return None


def _welded_inertia(m, d, bodies) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(mass [kg], centre of mass (3,) [m], inertia about it (3, 3) [kg m^2], each body's distance
    from it (n,) [m])`` of MuJoCo's ``bodies`` together, in the world frame of ``d``'s kinematics."""
    masses = m.body_mass[bodies]
    mass = float(masses.sum())
    com = masses @ d.xipos[bodies] / mass if mass > 0 else d.xipos[bodies[0]].copy()
    rot = np.zeros((3, 3))
    for b, mb in zip(bodies, masses):
        R = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - com
        rot += R @ np.diag(m.body_inertia[b]) @ R.T + mb * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, rot, np.linalg.norm(d.xipos[bodies] - com, axis=1)


def _vec(a) -> str:
    """A short text of an array, 6 significant digits."""
    return "[" + ", ".join(f"{float(x):.6g}" for x in np.ravel(a)) + "]"
