"""The state manifold ``x = (q, v)`` and its tangent space of size ``2 nv``.

Errors, perturbations and all derivatives live on the tangent space:
``x1 (-) x0 = (pin.difference(q0, q1), v1 - v0)`` and
``x (+) dx = (pin.integrate(q, dq), v + dv)``. For flat models (vector-space and
SO(2) joints only) the batch functions are vectorized over many states.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .robot import Robot


class StateManifold:
    """Difference / integrate on ``x = (q, v)`` for one robot."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.nq, self.nv = robot.nq, robot.nv
        self.is_flat = robot.is_flat
        # flat models: which q entries are plain coordinates, which are (cos, sin) pairs
        lin_q, lin_v, so2_q, so2_v = [], [], [], []
        for j in list(self.model.joints)[1:]:
            if j.nq == j.nv:
                lin_q.extend(range(j.idx_q, j.idx_q + j.nq))
                lin_v.extend(range(j.idx_v, j.idx_v + j.nv))
            elif j.nq == 2 and j.nv == 1:
                so2_q.append(j.idx_q)
                so2_v.append(j.idx_v)
        self._lin_q, self._lin_v = np.array(lin_q, int), np.array(lin_v, int)
        self._so2_q, self._so2_v = np.array(so2_q, int), np.array(so2_v, int)

    @property
    def index_lists(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(lin_q, lin_v, so2_q, so2_v)``: the ``q`` and ``v`` indices of the plain coordinates and
        of the continuous joints' (cos, sin) pairs (flat models; what the compiled costs take)."""
        return self._lin_q, self._lin_v, self._so2_q, self._so2_v

    def difference(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """Tangent vector ``x1 (-) x0`` of size ``2 nv``."""
        nq = self.nq
        return np.concatenate([pin.difference(self.model, x0[:nq], x1[:nq]), x1[nq:] - x0[nq:]])

    def integrate(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """State ``x (+) dx``."""
        nq, nv = self.nq, self.nv
        return np.concatenate([pin.integrate(self.model, x[:nq], dx[:nv]), x[nq:] + dx[nv:]])

    def difference_batch(self, x_goal: np.ndarray, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Errors ``X[k] (-) x_goal`` for every row of ``X`` (K, nq+nv) -> (K, 2 nv)."""
        nq, nv = self.nq, self.nv
        K = X.shape[0]
        E = np.empty((K, 2 * nv)) if out is None else out
        E[:, nv:] = X[:, nq:] - x_goal[nq:]
        if self.is_flat:
            if self._lin_q.size:
                E[:, self._lin_v] = X[:, self._lin_q] - x_goal[self._lin_q]
            if self._so2_q.size:
                c, s = X[:, self._so2_q], X[:, self._so2_q + 1]
                cg, sg = x_goal[self._so2_q], x_goal[self._so2_q + 1]
                E[:, self._so2_v] = np.arctan2(cg * s - sg * c, cg * c + sg * s)
        else:  # one goal for every row: the row-wise batch (compiled where a subclass has it)
            E[:, :nv] = self.differences(np.broadcast_to(x_goal, X.shape), X)[:, :nv]
        return E

    def differences(self, Xref: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Errors ``X[k] (-) Xref[k]``, one goal per row, (K, 2 nv) for ``X``, ``Xref`` (K, nq+nv)."""
        nq, nv = self.nq, self.nv
        E = np.empty((X.shape[0], 2 * nv))
        E[:, nv:] = X[:, nq:] - Xref[:, nq:]
        for k in range(X.shape[0]):
            E[k, :nv] = pin.difference(self.model, Xref[k, :nq], X[k, :nq])
        return E

    def difference_jacobian_batch(self, x_goal: np.ndarray, X: np.ndarray) -> np.ndarray | None:
        """``d(X[k] (-) x_goal) / dX[k]`` on the tangent space, (K, 2nv, 2nv); ``None`` = identity."""
        return self.difference_jacobians(np.broadcast_to(x_goal, X.shape), X)

    def difference_jacobians(self, Xbar: np.ndarray, X: np.ndarray) -> np.ndarray | None:
        """``d(X[k] (-) Xbar[k]) / dX[k]`` on the tangent space, one goal per row, (K, 2nv, 2nv);
        ``None`` = identity (flat models)."""
        if self.is_flat:
            return None
        nv = self.nv
        Jac = np.zeros((X.shape[0], 2 * nv, 2 * nv))
        Jac[:, nv:, nv:] = np.eye(nv)
        Jac[:, :nv, :nv] = self.configuration_difference_jacobians(Xbar, X)
        return Jac

    def configuration_difference_jacobians(self, Xbar: np.ndarray, X: np.ndarray) -> np.ndarray:
        """``d(q_k (-) qbar_k) / dq_k`` (K, nv, nv), one goal per row of ``Xbar``, ``X`` (K, nq+nv)
        (``pin.dDifference``, ``ARG1``): the configuration block of :meth:`difference_jacobians`."""
        nq, nv = self.nq, self.nv
        Jq = np.empty((X.shape[0], nv, nv))
        for k in range(X.shape[0]):
            Jq[k] = pin.dDifference(self.model, Xbar[k, :nq], X[k, :nq], pin.ARG1)
        return Jq

    def random_state(self, rng: np.random.Generator, velocity_scale: float = 1.0) -> np.ndarray:
        """A random state: a random configuration within the joint limits (bounded to +-pi
        where a limit is absent or huge) and normal velocities."""
        model = self.model
        lo = np.maximum(model.lowerPositionLimit, -np.pi)
        hi = np.minimum(model.upperPositionLimit, np.pi)
        q = pin.neutral(model)
        for j in list(model.joints)[1:]:
            iq, nqj = j.idx_q, j.nq
            if j.nq == j.nv:
                a, b = lo[iq : iq + nqj], hi[iq : iq + nqj]
                bad = ~(a < b)
                a = np.where(bad, -1.0, a)
                b = np.where(bad, 1.0, b)
                q[iq : iq + nqj] = rng.uniform(a, b)
            elif j.nq == 2 and j.nv == 1:
                th = rng.uniform(-np.pi, np.pi)
                q[iq : iq + 2] = np.cos(th), np.sin(th)
            else:
                dq = np.zeros(model.nv)
                dq[j.idx_v : j.idx_v + j.nv] = rng.normal(size=j.nv)
                q = pin.integrate(model, q, dq)
        v = velocity_scale * rng.normal(size=model.nv)
        return np.concatenate([q, v])
