"""The reach's cost: :class:`~nvc_pin.ocp.cost.QuadraticCost` with a control reference and a soft limit wall.

.. math::
    l(x, u) = \\tfrac12 e^T Q e + \\tfrac12 (u - u_{ref})^T R_u (u - u_{ref})
              + \\tfrac12 w \\sum_j \\big(\\max(0, q_j - b_j^+)^2 + \\max(0, b_j^- - q_j)^2\\big),

``m(x_N) = 1/2 e_N^T P e_N`` plus the same wall term. ``u_ref`` is the goal's gravity torque, so
holding the arm at the goal costs nothing (the goal is the optimum, not a sagging compromise).
The wall starts at ``b^- = lower + margin / 2`` and ``b^+ = upper - margin / 2`` (the goal makers
keep a whole margin, :attr:`~nvc_pin.systems.reach.postures.BoundedJoint.margin`), so it is zero at and
near such a goal and leaves the terminal LQR weight exact there.

Every term is computed by :meth:`ReachCost.total` and :meth:`ReachCost.total_and_gradients`, the
two methods NVC's rollouts use; :meth:`ReachCost.native_state_cost_args` is ``None`` so that no
compiled pass computes the cost without the reference and the wall. A controller that reads
``R_u`` itself instead (:class:`~nvc_pin.control.baselines.ilqr.ILQR`'s backward pass) sees neither.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...model.robot import Robot
from ...ocp.cost import QuadraticCost
from ...validation import positive_float
from .postures import bounded_joints, joint_scales


class ReachCost(QuadraticCost):
    """Quadratic cost with ``u - u_ref`` in the control term and a soft wall at the position limits.

    Args:
        robot, Q, x_goal, P, R_u: as :class:`~nvc_pin.ocp.cost.QuadraticCost`.
        u_ref: the control that costs nothing (nu,) [N m or N]; default zeros.
        limit_weight: ``w`` of the wall [1/(rad^2 s)] (prismatic joints per
            :data:`~nvc_pin.systems.reach.postures.PRISMATIC_SCALE` m); 0 turns it off.
    """

    def __init__(self, robot: Robot, Q: npt.ArrayLike, x_goal: npt.ArrayLike | None = None, *,
                 P: npt.ArrayLike | None = None, R_u: npt.ArrayLike | None = None,
                 u_ref: npt.ArrayLike | None = None, limit_weight: float = 0.0):
        super().__init__(robot, Q, x_goal=x_goal, P=P, R_u=R_u)
        #: the state terms alone (``R_u`` None): their compiled pass, without the control term's einsum
        self._state = QuadraticCost(robot, self.Q, x_goal=self.x_goal, P=self.P)
        self._R = np.zeros((robot.nu, robot.nu)) if self.R_u is None else self.R_u
        self.u_ref = np.zeros(robot.nu) if u_ref is None else np.asarray(u_ref, dtype=float).reshape(robot.nu)
        self.limit_weight = positive_float(limit_weight, "limit_weight", allow_zero=True)
        joints = bounded_joints(robot) if self.limit_weight > 0 else []
        scale = joint_scales(robot)
        self._iq = np.array([b.idx_q for b in joints], dtype=int)
        self._iv = np.array([b.idx_v for b in joints], dtype=int)
        self._lo = np.array([b.lower + 0.5 * b.margin for b in joints])
        self._hi = np.array([b.upper - 0.5 * b.margin for b in joints])
        self._w = self.limit_weight / scale[self._iv] ** 2 if joints else np.zeros(0)

    def native_state_cost_args(self) -> None:
        """``None``: the compiled state cost knows neither the reference nor the wall."""
        return None

    def native_cost_args(self) -> None:
        """``None``: no compiled pass knows the reference or the wall."""
        return None

    def _wall(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per row the wall's cost (K,) and its gradient on the bounded joints (K, nb)."""
        if self._iq.size == 0:
            return np.zeros(X.shape[0]), np.zeros((X.shape[0], 0))
        q = X[:, self._iq]
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged rollout costs inf
            d = q - np.minimum(np.maximum(q, self._lo), self._hi)
            return 0.5 * (d * d) @ self._w, d * self._w

    def _past_the_wall(self, X: np.ndarray) -> bool:
        """Whether a bounded joint of a row of ``X`` is past its wall (or not finite)."""
        if self._iq.size == 0:
            return False
        q = X[:, self._iq]
        return not ((q <= self._hi).all() and (q >= self._lo).all())

    def _wall_total(self, X: np.ndarray) -> float:
        """``sum_k`` of the wall's cost over the rows of ``X``, 0 without a bounded joint past its wall."""
        return float(self._wall(X)[0].sum()) if self._past_the_wall(X) else 0.0

    def wall(self, X: np.ndarray) -> np.ndarray:
        """The wall term of every state (K,) [cost/s]: 0 a half margin inside the limits."""
        return self._wall(np.atleast_2d(X))[0]

    def running(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """``l(x_k, u_k)`` of every row, (K,)."""
        out = self._state.running(X) + self._wall(X)[0]
        if U is not None:
            dU = U - self.u_ref
            out += 0.5 * np.einsum("ki,ki->k", dU, dU @ self._R)
        return out

    def total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        """``J`` of a trajectory ``X`` (N+1, nx) under ``U`` (N, nu) (the wall on every state, times ``dt``)."""
        dU = U - self.u_ref
        return self._state.total(X, U, dt) + 0.5 * dt * float((dU * (dU @ self._R)).sum()) + dt * self._wall_total(X)

    def total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        """``(J, Gx, Gu)`` as :meth:`QuadraticCost.total_and_gradients`, with ``Gu = dt R_u (u - u_ref)``
        and the wall's gradient added to ``Gx``."""
        J, Gx, _ = self._state.total_and_gradients(X, U, dt)
        dU = U - self.u_ref
        Gu = dt * (dU @ self._R)
        J += 0.5 * float((dU * Gu).sum())
        if self._past_the_wall(X):
            c, g = self._wall(X)
            J += dt * float(c.sum())
            Gx[:, self._iv] += dt * g
        return J, Gx, Gu
