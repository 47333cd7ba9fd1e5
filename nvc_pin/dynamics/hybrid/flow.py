"""Partial steps of the stance flow: one integration step of any length ``h`` [s].

An impact inside a control step splits it into ``[0, s]`` and ``[s, dt]``; both pieces are
one step of the scheme with length ``s`` and ``dt - s``. The step is a smooth function of
``(x, u, h)``, so the located event time ``s(x, u)`` and the whole step can be
differentiated (:mod:`.discretization`).

* :class:`EulerFlow`: semi-implicit Euler ``v' = v + h a(x, u)``, ``q' = q (+) h v'``, with
  Jacobians ``(Phi_x, Phi_u, Phi_h)`` on the tangent space.
* :class:`RK4Flow`: classical RK4 on the same dynamics, values only (for the plant).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .contact import StanceDynamics


class EulerFlow:
    """Semi-implicit Euler step of length ``h`` of the stance dynamics."""

    name = "euler"

    def __init__(self, stance: StanceDynamics, flat: bool):
        self.stance = stance
        self.model = stance.model
        self.flat = flat

    def from_acceleration(self, x: np.ndarray, a: np.ndarray, h: float) -> np.ndarray:
        """The step of length ``h`` given the acceleration ``a`` at ``x`` (it does not depend on ``h``)."""
        nq = self.model.nq
        vn = x[nq:] + h * a
        return np.concatenate([pin.integrate(self.model, x[:nq], h * vn), vn])

    def step(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """``Phi(x, u, h)``."""
        nq = self.model.nq
        return self.from_acceleration(x, self.stance.acceleration(x[:nq], x[nq:], u), h)

    def jacobians(self, x: np.ndarray, u: np.ndarray, h: float):
        """``(Phi, Phi_x (2nv, 2nv), Phi_u (2nv, nu), Phi_h (2nv,))``."""
        model = self.model
        nq, nv = model.nq, model.nv
        q, v = x[:nq], x[nq:]
        a, A, Bv, Mu = self.stance.derivatives(q, v, u)
        vn = v + h * a
        dvn_dx = np.hstack([h * A, np.eye(nv) + h * Bv])
        dvn_du = h * Mu
        Fx = np.empty((2 * nv, 2 * nv))
        Fx[nv:] = dvn_dx
        Fh = np.empty(2 * nv)
        Fh[nv:] = a
        if self.flat:
            Fx[:nv] = h * dvn_dx
            Fx[:nv, :nv] += np.eye(nv)
            Fu = np.vstack([h * dvn_du, dvn_du])
            Fh[:nv] = vn + h * a
        else:
            Jq = pin.dIntegrate(model, q, h * vn, pin.ARG0)
            Jv = pin.dIntegrate(model, q, h * vn, pin.ARG1)
            Fx[:nv] = h * Jv @ dvn_dx
            Fx[:nv, :nv] += Jq
            Fu = np.vstack([h * Jv @ dvn_du, dvn_du])
            Fh[:nv] = Jv @ (vn + h * a)
        xn = np.concatenate([pin.integrate(model, q, h * vn), vn])
        return xn, Fx, Fu, Fh


class RK4Flow:
    """Classical RK4 step of length ``h`` of the stance dynamics (values only)."""

    name = "rk4"

    def __init__(self, stance: StanceDynamics, flat: bool):
        self.stance = stance
        self.model = stance.model

    def _f(self, x, u):
        nq = self.model.nq
        return np.concatenate([x[nq:], self.stance.acceleration(x[:nq], x[nq:], u)])

    def _oplus(self, x, dx):
        nq, nv = self.model.nq, self.model.nv
        return np.concatenate([pin.integrate(self.model, x[:nq], dx[:nv]), x[nq:] + dx[nv:]])

    def step(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """``Phi(x, u, h)``."""
        k1 = self._f(x, u)
        k2 = self._f(self._oplus(x, 0.5 * h * k1), u)
        k3 = self._f(self._oplus(x, 0.5 * h * k2), u)
        k4 = self._f(self._oplus(x, h * k3), u)
        return self._oplus(x, h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))

    def jacobians(self, x, u, h):  # pragma: no cover - documented limitation
        raise NotImplementedError("RK4Flow has no Jacobians; use EulerFlow for the controller's model")


FLOWS = {"euler": EulerFlow, "rk4": RK4Flow}
