"""Continuous-time dynamics ``vdot = a(q, v, u) = ABA(q, v, B u)`` and their derivatives.

``pin.computeABADerivatives`` gives ``da/dq`` and ``da/dv`` (on the tangent space) and
``data.Minv = da/dtau``; ``da/du = Minv B``. One ``pin.Data`` is reused for every call.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.robot import Robot


class Dynamics:
    """Forward dynamics of a :class:`Robot` with its actuation ``B``.

    The methods take ``q`` (nq,), ``v`` (nv,) [rad/s or m/s] and ``u`` (nu,) and return
    accelerations [rad/s^2 or m/s^2]. Returned arrays are fresh copies.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.B = np.ascontiguousarray(robot.actuation)

    def tau(self, u: np.ndarray) -> np.ndarray:
        """Generalized force ``B u`` [N, N m]."""
        return self.B @ u

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``a = M(q)^-1 (B u - h(q, v))``."""
        return pin.aba(self.model, self.data, q, v, self.B @ u)

    def derivatives(self, q: np.ndarray, v: np.ndarray, u: np.ndarray):
        """``(a, da/dq, da/dv, da/du)`` with shapes (nv,), (nv, nv), (nv, nv), (nv, nu)."""
        d = self.data
        pin.computeABADerivatives(self.model, d, q, v, self.B @ u)
        return d.ddq.copy(), d.ddq_dq.copy(), d.ddq_dv.copy(), d.Minv @ self.B
