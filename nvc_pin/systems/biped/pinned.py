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

from ...dynamics.hybrid.contact import StanceDynamics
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


def leg_length(robot: Robot) -> float:
    """The stance leg's hip-to-toe distance [m]: ``toe1`` sits on the leg's ``-z`` axis.

    Raises:
        InvalidParameter: the toe frame is rotated or off that axis (the chain's map assumes it).
    """
    fm = robot.model
    toe = fm.frames[fm.getFrameId(STANCE_FRAME)].placement
    p = toe.translation
    if not (np.allclose(toe.rotation, np.eye(3)) and abs(p[0]) + abs(p[1]) == 0.0 and p[2] < 0.0):
        raise InvalidParameter("robot", fm.name, f"the biped's model with {STANCE_FRAME!r} on the leg's -z axis "
                               f"(got the placement translation {p.tolist()})")
    return float(-p[2])


class PinnedStance(StanceDynamics):
    """The biped's stance dynamics computed on the pinned chain: :class:`StanceDynamics`'s interface
    and its numbers wherever the contact holds (the state's hip is where the stance leg puts it and
    the toe is at rest), at the cost of a 3-dof ABA instead of a 5-dof contact solve.

    The floating acceleration (5,) of the state ``x = (q, v)`` is

    .. math::
        a = E(\\varphi)\\,\\mathrm{ABA}_p(P q,\\; P v,\\; S(\\varphi)^T \\tau) + c(\\varphi, \\dot\\varphi),

    with ``P`` the angle map of :func:`to_pinned`, ``S`` the velocity map of :func:`from_pinned`
    (``tau_p = S^T tau``, slides included, so a push on the hip carries over), ``E`` the angles' and
    the hip's dependence on the chain's acceleration and ``c`` the hip's centripetal term
    (:func:`floating_acceleration`). It reads only the angles and their rates: it is the acceleration
    of the contact-consistent state with those angles. Its derivatives (:meth:`derivatives`) are exact
    for this map (chain rule through ``computeABADerivatives``); along the contact manifold they equal
    ``computeConstraintDynamicsDerivatives`` (tested). The contact force is the slides' row of
    ``rnea(q, v, a) - tau``. The inherited contact workspace (``cmodels``, ``settings``) stays: the
    reference twin and the compiled loops' constructor use it.
    """

    def __init__(self, robot: Robot):
        chain = pinned_stance_model(robot)  # refuses a robot that is not the biped
        super().__init__(robot.model, robot.actuation, STANCE_FRAME)
        self.chain = chain
        self.chain_data = self.chain.createData()
        self.leg = leg_length(robot)
        self.indices = tuple(robot.model.getJointId(n) - 1 for n in FLOATING_JOINTS)
        if self.indices != (0, 1, 2, 3, 4) or robot.model.nq != 5:
            raise InvalidParameter("robot", robot.model.name, f"the biped's model with the joints {FLOATING_JOINTS} "
                                   "in that order")
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        #: the angle map ``q_p = P q`` (3, 5)
        self._P = np.array([[0, 0, 1, 0, 0], [0, 0, -1, 1, 0], [0, 0, -1, 0, 1]], dtype=float)

    def _chain_args(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray):
        phi, L = q[2], self.leg
        tau_p = np.array([L * np.cos(phi) * tau[0] - L * np.sin(phi) * tau[1] + tau[2] + tau[3] + tau[4],
                          tau[3], tau[4]])
        return (np.array([phi, q[3] - phi, q[4] - phi]), np.array([v[2], v[3] - v[2], v[4] - v[2]]), tau_p)

    def _floating(self, phi: float, w: float, a_p: np.ndarray) -> np.ndarray:
        L, c, s = self.leg, np.cos(phi), np.sin(phi)
        al = a_p[0]
        return np.array([L * (c * al - s * w * w), L * (-s * al - c * w * w), al, al + a_p[1], al + a_p[2]])

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The floating acceleration ``a`` (5,) [m/s^2, rad/s^2] of the class docstring."""
        tau = self._tau(q, u)
        a_p = pin.aba(self.chain, self.chain_data, *self._chain_args(q, v, tau))
        a = self._floating(q[2], v[2], a_p)
        self._last = (q.copy(), v.copy(), a, tau)
        return a.copy()

    def contact_force(self) -> np.ndarray:
        """Contact force (3,) [N], world-aligned (x, y, z), of the last call: the slides' row of
        ``rnea(q, v, a) - tau`` (the toe's force moves the hip's slides one for one)."""
        if self._last is None:
            return np.zeros(3)
        q, v, a, tau = self._last
        f = pin.rnea(self.model, self.data, q, v, a) - tau
        return np.array([f[0], 0.0, f[1]])

    def derivatives(self, q: np.ndarray, v: np.ndarray, u: np.ndarray):
        """``(a, da/dq, da/dv, da/du)`` with shapes (5,), (5, 5), (5, 5), (5, nu), exact for the map
        of the class docstring."""
        tau = self._tau(q, u)
        q_p, v_p, tau_p = self._chain_args(q, v, tau)
        cd = self.chain_data
        pin.computeABADerivatives(self.chain, cd, q_p, v_p, tau_p)
        a_p, Aq, Av, Mi = cd.ddq.copy(), cd.ddq_dq, cd.ddq_dv, cd.Minv
        phi, w, L = q[2], v[2], self.leg
        c, s = np.cos(phi), np.sin(phi)
        P = self._P
        St = np.array([[L * c, -L * s, 1, 1, 1], [0, 0, 0, 1, 0], [0, 0, 0, 0, 1]])
        dq_p = Aq @ P
        dq_p[:, 2] += Mi[:, 0] * (-L * s * tau[0] - L * c * tau[1])
        dv_p = Av @ P
        dt_p = Mi @ St
        E = np.array([[L * c, 0, 0], [-L * s, 0, 0], [1, 0, 0], [1, 1, 0], [1, 0, 1]])
        al = a_p[0]
        dadq, dadv = E @ dq_p, E @ dv_p
        dadq[0, 2] += L * (-s * al - c * w * w)
        dadq[1, 2] += L * (-c * al + s * w * w)
        dadv[0, 2] += -2.0 * L * s * w
        dadv[1, 2] += -2.0 * L * c * w
        a = self._floating(phi, w, a_p)
        self._last = (q.copy(), v.copy(), a, tau)
        return a.copy(), dadq, dadv, (E @ dt_p) @ self.B
