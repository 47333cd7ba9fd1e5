"""A soft wall at position limits, a term of :class:`~nvc_pin.ocp.cost.QuadraticCost`.

.. math::
    W(x) = \\tfrac12 \\sum_j w_j\\, d_j^2,\\qquad d_j = q_j - \\mathrm{clamp}(q_j, b_j^-, b_j^+),

zero between the bounds ``b^-`` and ``b^+``, quadratic past them. The cost charges ``dt W(x_k)`` on
every state of the horizon, the last one included, so that a plan is steered off a limit before it
reaches it. The compiled passes compute the same term (:meth:`LimitWall.native_args`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter
from ..model.robot import Robot
from ..validation import as_vector


class LimitWall:
    """The wall of :math:`W` on some of a robot's coordinates.

    Args:
        robot: the robot.
        idx_q: the configuration index of each walled coordinate (plain revolute or prismatic ones,
            whose tangent index is ``idx_v``).
        idx_v: their tangent (velocity) indices.
        lower, upper: the bounds ``b^-`` and ``b^+`` [rad or m], ``lower <= upper``.
        weight: ``w`` per coordinate [cost / (unit^2 s)], >= 0.

    Raises:
        InvalidParameter: indices outside the robot, lists of different lengths, ``lower > upper``
            or a negative weight; ShapeError, NonFiniteError: bounds or weights not finite.
    """

    def __init__(self, robot: Robot, idx_q: npt.ArrayLike, idx_v: npt.ArrayLike, lower: npt.ArrayLike,
                 upper: npt.ArrayLike, weight: npt.ArrayLike):
        self.idx_q = np.asarray(idx_q, dtype=np.int32).reshape(-1)
        self.idx_v = np.asarray(idx_v, dtype=np.int32).reshape(-1)
        nb = self.idx_q.size
        if self.idx_v.size != nb:
            raise InvalidParameter("idx_v", self.idx_v.tolist(), f"{nb} tangent indices, one per idx_q")
        if nb and (self.idx_q.min() < 0 or self.idx_q.max() >= robot.nq):
            raise InvalidParameter("idx_q", self.idx_q.tolist(), f"configuration indices in [0, {robot.nq})")
        if nb and (self.idx_v.min() < 0 or self.idx_v.max() >= robot.nv):
            raise InvalidParameter("idx_v", self.idx_v.tolist(), f"tangent indices in [0, {robot.nv})")
        self.lower = as_vector(lower, nb, "lower")
        self.upper = as_vector(upper, nb, "upper")
        self.weight = as_vector(np.broadcast_to(np.asarray(weight, dtype=float), (nb,)), nb, "weight")
        if np.any(self.lower > self.upper):
            raise InvalidParameter("lower", self.lower.tolist(), f"bounds at most upper = {self.upper.tolist()}")
        if np.any(self.weight < 0):
            raise InvalidParameter("weight", self.weight.tolist(), "weights >= 0")

    @property
    def size(self) -> int:
        """The number of walled coordinates."""
        return int(self.idx_q.size)

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per row of ``X`` (K, nx): ``W(x)`` (K,) [cost/s] and its gradient on the walled
        coordinates (K, size), ``w d``."""
        X = np.atleast_2d(X)
        q = X[:, self.idx_q]
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged rollout costs inf
            d = q - np.minimum(np.maximum(q, self.lower), self.upper)
            return 0.5 * (d * d) @ self.weight, d * self.weight

    def crossed(self, X: np.ndarray) -> bool:
        """Whether a walled coordinate of a row of ``X`` is past its bound (or not finite)."""
        q = np.atleast_2d(X)[:, self.idx_q]
        return not ((q <= self.upper).all() and (q >= self.lower).all())

    def add_to(self, X: np.ndarray, dt: float, Gx: np.ndarray | None = None) -> float:
        """``dt sum_k W(x_k)`` over the rows of ``X`` (0 when none is past a bound); with ``Gx``
        (K, 2nv) also adds ``dt w d`` to its walled columns."""
        if self.size == 0 or not self.crossed(X):
            return 0.0
        c, g = self.evaluate(X)
        if Gx is not None:
            Gx[:, self.idx_v] += dt * g
        return dt * float(c.sum())

    def native_args(self) -> tuple:
        """``(idx_q, idx_v, lower, upper, weight)``, the compiled passes' form."""
        return self.idx_q, self.idx_v, self.lower, self.upper, self.weight

    @staticmethod
    def none_args() -> tuple:
        """The compiled passes' form of no wall."""
        empty_i, empty = np.zeros(0, dtype=np.int32), np.zeros(0)
        return empty_i, empty_i, empty, empty, empty
