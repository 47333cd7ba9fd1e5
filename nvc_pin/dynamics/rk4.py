"""Classical Runge-Kutta 4 on the configuration manifold: :class:`RK4`.

Stage states are ``x (+) c dt k_i`` (``c`` = 0, 1/2, 1/2, 1; ``(+)`` integrates ``q`` with
``pin.integrate`` and adds ``v``), the update ``x (+) dt (k_1 + 2 k_2 + 2 k_3 + k_4) / 6``:
exactly classical RK4 on flat models. :meth:`RK4.step_jacobians` differentiates it stage by
stage (``pin.dIntegrate`` included); the horizon sweeps are the loops of
:class:`~nvc_pin.dynamics.discretization_base.Discretization`. No compiled path: a plant's
scheme more than a controller's model.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .discretization_base import Discretization


class RK4(Discretization):
    """Classical RK4 on the manifold: stages at ``x (+) c dt k_i``, update ``x (+) dt K``."""

    name = "rk4"

    def _oplus(self, x, dx):
        nq, nv = self.model.nq, self.model.nv
        return np.concatenate([pin.integrate(self.model, x[:nq], dx[:nv]), x[nq:] + dx[nv:]])

    def _oplus_jac(self, x, dx):
        """``d(x (+) dx)/dx`` and ``d(x (+) dx)/d(dx)``, both (2nv, 2nv)."""
        nq, nv = self.model.nq, self.model.nv
        Jx = np.eye(2 * nv)
        Jd = np.eye(2 * nv)
        Jx[:nv, :nv] = pin.dIntegrate(self.model, x[:nq], dx[:nv], pin.ARG0)
        Jd[:nv, :nv] = pin.dIntegrate(self.model, x[:nq], dx[:nv], pin.ARG1)
        return Jx, Jd

    def _f(self, x, u):
        nq = self.model.nq
        return np.concatenate([x[nq:], self.dynamics.acceleration(x[:nq], x[nq:], u)])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One RK4 step."""
        dt = self.dt
        k1 = self._f(x, u)
        k2 = self._f(self._oplus(x, 0.5 * dt * k1), u)
        k3 = self._f(self._oplus(x, 0.5 * dt * k2), u)
        k4 = self._f(self._oplus(x, dt * k3), u)
        return self._oplus(x, dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))

    def _f_jac(self, x, u):
        nq, nv = self.model.nq, self.model.nv
        a, A, Bv, M = self.dynamics.derivatives(x[:nq], x[nq:], u)
        Df = np.zeros((2 * nv, 2 * nv))
        Df[:nv, nv:] = np.eye(nv)
        Df[nv:, :nv] = A
        Df[nv:, nv:] = Bv
        Du = np.zeros((2 * nv, self.robot.nu))
        Du[nv:] = M
        return np.concatenate([x[nq:], a]), Df, Du

    def step_jacobians(self, x: np.ndarray, u: np.ndarray):
        """``(x', F_x, F_u)`` of one RK4 step, differentiated through every stage."""
        dt = self.dt
        ks, Dks, Eks = [], [], []
        k, Dk, Ek = None, None, None
        for c in (0.0, 0.5, 0.5, 1.0):
            if c == 0.0:
                xs, Dxs, Exs = x, np.eye(self.robot.ndx), np.zeros((self.robot.ndx, self.robot.nu))
            else:
                d = c * dt * k
                xs = self._oplus(x, d)
                Jx, Jd = self._oplus_jac(x, d)
                Dxs = Jx + c * dt * Jd @ Dk
                Exs = c * dt * Jd @ Ek
            k, Df, Du = self._f_jac(xs, u)
            Dk = Df @ Dxs
            Ek = Df @ Exs + Du
            ks.append(k)
            Dks.append(Dk)
            Eks.append(Ek)
        w = (1.0, 2.0, 2.0, 1.0)
        K = sum(wi * ki for wi, ki in zip(w, ks)) / 6.0
        DK = sum(wi * Di for wi, Di in zip(w, Dks)) / 6.0
        EK = sum(wi * Ei for wi, Ei in zip(w, Eks)) / 6.0
        Jx, Jd = self._oplus_jac(x, dt * K)
        return self._oplus(x, dt * K), Jx + dt * Jd @ DK, dt * Jd @ EK
