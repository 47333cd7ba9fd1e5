"""The biped's stance as a fixed-base chain pinned at the stance toe: the same dynamics, three
coordinates instead of five and no contact solve.

With ``toe1`` held at a point ``p`` of the ground, the floating model
(:mod:`~nvc_pin.systems.biped.model`: ``q = [x_hip, z_hip, q1, q2, q3]``, absolute angles) has three
degrees of freedom left. They are those of a chain rooted at the toe: an unactuated revolute
"ankle" with the stance leg's absolute angle ``phi = q1``, and at the hip (1 m up the leg) the
swing leg and the torso, relative to the stance leg:

.. math::
    q_p = (q_1,\\; q_2 - q_1,\\; q_3 - q_1),\\qquad
    x_{hip} = p_x + \\sin q_1,\\quad z_{hip} = p_z + \\cos q_1 .

The chain's bodies are the floating model's, moved into the toe's frame, so its ABA equals
``pin.constraintDynamics`` with the stance contact (:class:`~nvc_pin.dynamics.hybrid.contact.StanceDynamics`)
wherever the contact holds exactly (tested to rounding). Generalized forces map by virtual work,
``tau_p = T^T tau`` with ``v = T v_p``: the motors (``tau = B u``) act as ``tau_p = (0, u_m, -u_s - u_m)``
(the ankle is passive). Pinocchio's fixed-base algorithms, and the project's generated step, run on
it directly, which is what makes it the cheaper stance step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...model.robot import Robot
from .model import LEG_JOINTS, STANCE_FRAME

#: the floating model's joints, in its order: the hip's two slides, then the three angles
FLOATING_JOINTS = ("hip_x", "hip_z", "leg1", "leg2", "torso")


def _joint(model: pin.Model, name: str) -> int:
    if not model.existJointName(name):
        raise InvalidParameter("robot", model.name, f"the biped's model with a joint {name!r}")
    return model.getJointId(name)


def pinned_stance_model(robot: Robot) -> pin.Model:
    """The fixed-base chain of the module docstring, built from ``robot``'s own inertias (so a scaled
    torso or leg carries over): joint 1 the ankle at the origin (revolute about ``+y``), joints 2 and 3
    the swing leg and the torso at the hip.

    Raises:
        InvalidParameter: ``robot`` is not the biped (:func:`~nvc_pin.systems.biped.model.make_robot`).
    """
    fm = robot.model
    ids = {name: _joint(fm, name) for name in FLOATING_JOINTS}
    hip = fm.inertias[ids["hip_z"]] + fm.inertias[ids["hip_x"]]
    if np.abs(hip.inertia).max() > 0 or np.abs(hip.lever).max() > 0:
        raise InvalidParameter("robot", fm.name, "a hip that is a point mass at the legs' joint (it turns with the "
                               "stance leg in the pinned chain, not in the floating model)")
    toe = fm.frames[fm.getFrameId(STANCE_FRAME)]
    if toe.parentJoint != ids[LEG_JOINTS[0]]:
        raise InvalidParameter("robot", fm.name, f"the biped's model with {STANCE_FRAME!r} on the stance leg")
    # the stance leg's frame seen from the toe (same orientation, origin at the toe)
    leg_in_toe = toe.placement.inverse()
    m = pin.Model()
    m.name = "biped3link_pinned"
    ankle = m.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "ankle")
    m.appendBodyToJoint(ankle, leg_in_toe.act(fm.inertias[ids["leg1"]]), pin.SE3.Identity())
    # the hip's mass sits at the stance leg's frame origin (the hip), whatever the slides' frames
    m.appendBodyToJoint(ankle, leg_in_toe.act(hip), pin.SE3.Identity())
    for name in ("leg2", "torso"):
        j = m.addJoint(ankle, pin.JointModelRY(), leg_in_toe * fm.jointPlacements[ids[name]], name)
        m.appendBodyToJoint(j, fm.inertias[ids[name]], pin.SE3.Identity())
    m.gravity = fm.gravity
    return m


def to_pinned(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(q_p, v_p)`` (3,), (3,) of a floating state ``x`` (10,) in stance."""
    q, v = x[:5], x[5:]
    return (np.array([q[2], q[3] - q[2], q[4] - q[2]]), np.array([v[2], v[3] - v[2], v[4] - v[2]]))


def from_pinned(q_p: np.ndarray, v_p: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """The floating state (10,) of a pinned one, the stance toe at ``toe`` = (x, z) [m] on the ground."""
    phi, dphi = q_p[0], v_p[0]
    q = np.array([toe[0] + np.sin(phi), toe[1] + np.cos(phi), phi, phi + q_p[1], phi + q_p[2]])
    v = np.array([np.cos(phi) * dphi, -np.sin(phi) * dphi, dphi, dphi + v_p[1], dphi + v_p[2]])
    return np.concatenate([q, v])


def pinned_forces(tau: np.ndarray) -> np.ndarray:
    """The pinned generalized forces (3,) of floating ones ``tau`` (5,) on the angles, by virtual work
    (``v = S v_p``, ``tau_p = S^T tau``): ``(tau_1 + tau_2 + tau_3, tau_2, tau_3)``; the slides'
    forces, zero for the motors, are not mapped."""
    return np.array([tau[2] + tau[3] + tau[4], tau[3], tau[4]])


def floating_acceleration(q_p: np.ndarray, v_p: np.ndarray, a_p: np.ndarray) -> np.ndarray:
    """The floating acceleration (5,) of a pinned motion: the angles' from ``a_p`` and the hip's
    ``d^2/dt^2 (sin q1, cos q1)``."""
    phi, w, al = q_p[0], v_p[0], a_p[0]
    a1 = al
    return np.array([np.cos(phi) * al - np.sin(phi) * w * w, -np.sin(phi) * al - np.cos(phi) * w * w,
                     a1, a1 + a_p[1], a1 + a_p[2]])
