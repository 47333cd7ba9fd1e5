"""Plastic impact map ``Omega`` from ``pin.impulseDynamics`` and its Jacobian.

At touchdown the swing foot hits the ground and sticks (restitution ``r = 0``); the old
stance foot is released. With the new contact Jacobian ``J`` (at the swing foot):

.. math::  q^+ = q^-,\\qquad M(q)(v^+ - v^-) = J^T \\Lambda,\\qquad J v^+ = 0,

so the post-impact velocity of the new contact point is zero and the angular momentum
about it is conserved (no other impulsive force acts).

Pinocchio 4.1 facts used:

* the legacy ``impulseDynamics(model, data, q, v, J, r, damping)`` with a 3-row ``J`` and
  ``damping = 0`` silently returns wrong velocities: this module uses the constraint-model
  overload with a small proximal ``mu`` (below);
* ``computeImpulseDynamicsDerivatives`` does not clear ``data.dvc_dq`` between calls: the
  second and later calls return a wrong ``dv+/dq`` (found here: 0.09 off on the biped after
  one call at another state). :meth:`PlasticImpact.jacobian` zeroes it before each call;
  a test checks repeated calls against a fresh ``Data``;
* ``computeImpulseDynamicsDerivatives``: ``data.ddq_dq`` = ``dv+/dq`` but ``data.ddq_dv`` =
  ``d(v+ - v-)/dv-``, so ``dv+/dv- = I + ddq_dv``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .contact import contact_workspace

#: proximal regulariser of the impact. ``impulseDynamics`` does not iterate the proximal
#: loop, so its error is O(mu): measured on the biped, the post-impact foot velocity is
#: 2e-7 m/s at mu = 1e-8 and 2e-9 m/s at 1e-10 (still finite at 1e-11).
IMPACT_MU = 1e-10


class PlasticImpact:
    """``(q, v-) -> (q, v+)`` for a plastic impact at the frame ``frame``.

    Args:
        model: the Pinocchio model.
        frame: name of the frame that hits the ground (the swing foot before relabelling).
        mu: proximal regularisation (> 0).
        max_iter: proximal iterations (several, so the value is that of the unregularised
            problem, which the derivatives describe).
    """

    def __init__(self, model: pin.Model, frame: str, mu: float = IMPACT_MU, max_iter: int = 10):
        self.model = model
        self.frame = frame
        self.data, self.cmodels, self.cdatas = contact_workspace(model, frame)
        self.settings = pin.ProximalSettings(1e-13, mu, max_iter)

    def velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Post-impact velocity ``v+`` (nv,) [m/s, rad/s]."""
        return pin.impulseDynamics(self.model, self.data, q, v, self.cmodels, self.cdatas, 0.0, self.settings).copy()

    def impulse(self) -> np.ndarray:
        """Impulse (3,) [N s] at the new contact from the last call (world-aligned x, y, z)."""
        return np.asarray(self.cdatas[0].contact_force.linear).copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``Omega(x)``: the state (nq+nv,) right after the impact."""
        nq = self.model.nq
        return np.concatenate([x[:nq], self.velocity(x[:nq], x[nq:])])

    def jacobian(self, x: np.ndarray):
        """``(Omega(x), DOmega)`` with ``DOmega`` (2nv, 2nv) on the tangent space ``(dq, dv)``.

        .. math:: D\\Omega = \\begin{bmatrix} I & 0 \\\\ \\partial v^+/\\partial q & I + \\partial(v^+ - v^-)/\\partial v^- \\end{bmatrix}
        """
        nq, nv = self.model.nq, self.model.nv
        q, v = x[:nq], x[nq:]
        vp = self.velocity(q, v)
        self.data.dvc_dq[:] = 0.0  # stale between calls in Pinocchio 4.1 (module docstring)
        pin.computeImpulseDynamicsDerivatives(self.model, self.data, self.cmodels, self.cdatas, 0.0, self.settings)
        D = np.eye(2 * nv)
        D[nv:, :nv] = self.data.ddq_dq
        D[nv:, nv:] += self.data.ddq_dv
        return np.concatenate([q, vp]), D
