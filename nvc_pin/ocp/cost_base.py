"""The contract of a cost ``J(x0, U)``: :class:`Cost`.

.. math::  J = \\sum_{k=0}^{N-1} dt\\, l(x_k, u_k) + m(x_N)

sampled on the control grid, as in the paper's (2). A cost gives ``J`` of a trajectory
(:meth:`Cost.total`) and its gradients (:meth:`Cost.total_and_gradients`), from which
:class:`~nvc_pin.ocp.problem.ControlProblem` computes the discrete adjoint. The other members
declare what a faster path may use, each with a default that is always correct:

* :attr:`Cost.R_u`: the running control weight that a controller's own model of the cost may
  read (iLQR's backward pass, the mode insertion gradient's running-cost change); ``None``:
  no control term it can model;
* :meth:`Cost.checks_finite_states`: whether :meth:`Cost.total` is itself ``inf`` for a state
  that is not finite (then the caller skips its own check);
* :meth:`Cost.gain_weights`: the cost's quadratic model along a trajectory, for gains (the
  feedback rollout's Riccati pass, iLQR); ``None``: the constant ``dt Q`` and ``P``;
* :meth:`Cost.native_state_cost_args`, :meth:`Cost.native_cost_args`: the arguments of the
  compiled passes (:mod:`nvc_pin.backends.native`) that compute this very cost; ``None``: the
  compiled passes do not know it, the Python path runs.

Subclass it and define :meth:`~Cost.total` and :meth:`~Cost.total_and_gradients` for a cost of
your own (``demos/custom_cost.py``); :class:`~nvc_pin.ocp.cost.QuadraticCost` is the paper's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..model.robot import Robot


class Cost(ABC):
    """A cost on trajectories of one robot.

    Attributes:
        robot: the robot whose states (nq+nv) and controls (nu) the cost takes; set it in
            ``__init__``.
        R_u: running control weight (nu, nu) [cost/(unit u^2 s)] that a controller may model
            (``l`` holds ``1/2 (u - u_ref)^T R_u (u - u_ref)``), or ``None`` (default).
        u_ref: the control that term is measured from (nu,) [N m or N], or ``None`` (default): zero.
    """

    robot: Robot
    R_u: np.ndarray | None = None
    u_ref: np.ndarray | None = None

    @abstractmethod
    def total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        """``J`` of a trajectory: states ``X`` (N+1, nq+nv), controls ``U`` (N, nu), step ``dt`` [s]."""

    @abstractmethod
    def total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        """``(J, Gx, Gu)``: ``Gx[k] = dJ/dx_k`` on the tangent space (N+1, 2nv) (``dt grad l`` for
        ``k < N``, ``grad m`` at ``N``); ``Gu[k] = dJ/du_k`` beyond the dynamics (N, nu), or ``None``
        when ``J`` does not depend on ``U`` directly."""

    def running(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """``l(x_k, u_k)`` of every row (K,) [cost/s]; needed only with a non-``None`` :attr:`R_u`
        (by the mode insertion gradient)."""
        raise NotImplementedError(f"{type(self).__name__} has no running cost l(x, u); define running()")

    def checks_finite_states(self, X: np.ndarray) -> bool:
        """Whether :meth:`total` of ``X`` is itself ``inf`` when ``X`` is not finite, so that a
        caller need not check ``X`` first; ``False`` (default): the caller checks."""
        return False

    def gain_weights(self, X: np.ndarray, dt: float) -> np.ndarray | None:
        """The state Hessian model along ``X`` (N+1, nx) that gains are computed with, (N+1, 2nv, 2nv)
        (``dt`` included at the running states); ``None`` (default): the cost's constant ``dt Q`` and
        ``P`` (:class:`~nvc_pin.ocp.cost.QuadraticCost`'s)."""
        return None

    def native_state_cost_args(self) -> tuple | None:
        """The arguments of the compiled state cost after ``(model, X)`` with ``dt`` set apart,
        when the compiled passes compute exactly this cost (no control term); ``None`` (default):
        they do not."""
        return None

    def native_cost_args(self) -> tuple | None:
        """``(state_args, R_u, u_ref, wall)`` for a compiled pass that charges the control cost
        ``1/2 (u - u_ref)^T R_u (u - u_ref)`` and the limit wall itself
        (:meth:`QuadraticCost.native_cost_args <nvc_pin.ocp.cost.QuadraticCost.native_cost_args>`);
        ``None`` (default): no compiled pass computes this cost."""
        return None
