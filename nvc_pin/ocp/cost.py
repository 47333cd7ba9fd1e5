"""Quadratic objective of the paper's form (2), sampled on the control grid.

.. math::  J = \\sum_{k=0}^{N-1} dt\\, l(x_k, u_k) + m(x_N),\\quad
           l = \\tfrac12 e_k^T Q e_k + \\tfrac12 (u_k - u_{ref})^T R_u (u_k - u_{ref}) + W(x_k),\\quad
           m = \\tfrac12 e_N^T P e_N + W(x_N),

with the tangent-space error ``e = x (-) x_goal`` (``pin.difference`` on ``q``), so a
continuous joint's angle error wraps by itself. ``Q`` and ``P`` are (2nv x 2nv) on the
tangent ordering ``(dq, dv)``; ``R_u`` (nu x nu) is optional (0 in the paper's NVC,
used by steepest descent (14)), and so is the control reference ``u_ref`` it is measured from
(e.g. the gravity torque at the goal, so that holding the goal costs nothing), and so is a soft
wall ``W`` at position limits (:class:`~nvc_pin.ocp.limit_wall.LimitWall`, charged ``dt W`` on
every state).

When the compiled loops are available (:mod:`nvc_pin.backends.native`), the state terms of ``J``
and their gradient are computed in one compiled pass over the trajectory (the same formulas, equal
to rounding); ``backend="python"`` or ``NVC_PIN_NATIVE=0`` keeps the numpy path. The compiled NVC
update computes every term itself (:meth:`QuadraticCost.native_cost_args`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..backends.choice import compiled_module
from ..exceptions import InvalidParameter
from ..model.manifold import StateManifold
from ..model.robot import Robot
from ..validation import as_vector, as_weight_matrix
from .cost_base import Cost
from .limit_wall import LimitWall


class QuadraticCost(Cost):
    """Quadratic cost on the state error, optional control penalty.

    Args:
        robot: the robot.
        Q: running weight on the tangent error, a scalar, 2nv diagonal or (2nv, 2nv) [cost/(unit^2 s)].
        x_goal: goal state (nq+nv,); default the neutral configuration at rest.
        P: terminal weight, same forms as ``Q``; default 0.
        R_u: running control weight (nu,) or (nu, nu); default 0.
        u_ref: the control that costs nothing (nu,) [N m or N]; default zero. Needs ``R_u``.
        wall: a :class:`~nvc_pin.ocp.limit_wall.LimitWall` charged ``dt W(x_k)`` on every state
            (``k = 0..N``); default none.
        backend: ``"auto"`` (default): the state terms of ``J`` and their gradient in one compiled
            pass (module ``euler_sweeps``) when it built, else numpy's (equal to rounding);
            ``"python"``: always numpy's (and no compiled form for NVC's compiled update:
            :meth:`native_cost_args` is ``None``); ``"compiled"``: the compiled pass, or
            :class:`~nvc_pin.exceptions.NativeUnavailable` (:mod:`nvc_pin.backends.choice`).

    Raises:
        InvalidParameter: ``u_ref`` without ``R_u``, or a ``backend`` that is not one of the three;
            ShapeError, NonFiniteError: a ``u_ref`` of the wrong size or not finite (and the checks of
            the weights and the goal).
        NativeUnavailable: ``backend="compiled"`` without the compiled module.
    """

    def __init__(
        self,
        robot: Robot,
        Q: npt.ArrayLike,
        x_goal: npt.ArrayLike | None = None,
        *,
        P: npt.ArrayLike | None = None,
        R_u: npt.ArrayLike | None = None,
        u_ref: npt.ArrayLike | None = None,
        wall: LimitWall | None = None,
        backend: str = "auto",
    ):
        self.robot = robot
        self.manifold = StateManifold(robot)
        ndx = robot.ndx
        self.Q = as_weight_matrix(Q, ndx, "Q")
        self.P = np.zeros((ndx, ndx)) if P is None else as_weight_matrix(P, ndx, "P")
        self.R_u = None if R_u is None else as_weight_matrix(R_u, robot.nu, "R_u")
        if self.R_u is not None and not np.any(self.R_u):
            self.R_u = None
        if u_ref is not None:
            if self.R_u is None:
                raise InvalidParameter("u_ref", np.asarray(u_ref).tolist(), "a control reference with a control "
                                       "cost R_u (without one no term is measured from it)")
            u_ref = as_vector(u_ref, robot.nu, "u_ref")
            u_ref = None if not np.any(u_ref) else u_ref
        self.u_ref = u_ref
        if wall is not None and not isinstance(wall, LimitWall):
            raise InvalidParameter("wall", type(wall).__name__, "a LimitWall or None")
        self.wall = wall if wall is not None and wall.size else None
        self.x_goal = robot.neutral_state() if x_goal is None else robot.validate_state(x_goal, "x_goal")
        self._Q_diag = np.diag(self.Q).copy() if np.count_nonzero(self.Q - np.diag(np.diag(self.Q))) == 0 else None
        self._diag = bool(self._Q_diag is not None and np.count_nonzero(self.P - np.diag(np.diag(self.P))) == 0)
        self._native = compiled_module(backend, "QuadraticCost")
        m = self.manifold
        self._idx = tuple(np.ascontiguousarray(a, dtype=np.int32) for a in m.index_lists)
        self._no_grad = np.zeros((0, ndx))

    def _state_args(self) -> tuple:
        """``(x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v)``, the compiled state cost's form."""
        return (self.x_goal, self.Q, self.P, self._diag, self.manifold.is_flat, *self._idx)

    def _state_cost(self, X: np.ndarray, dt: float, G: np.ndarray | None) -> float:
        """Compiled state part of ``J`` (and ``G`` when given); see :meth:`total_and_gradients`."""
        return self._native.state_cost(self.robot.model, X, self._state_args(), dt, G is not None,
                                       self._no_grad if G is None else G)

    def _wall_total(self, X: np.ndarray, dt: float, Gx: np.ndarray | None = None) -> float:
        """``dt sum_k W(x_k)`` (0 without a wall), adding its gradient to ``Gx`` when given."""
        return 0.0 if self.wall is None else self.wall.add_to(X, dt, Gx)

    def _use_native(self, X: np.ndarray) -> bool:
        return self._native is not None and X.dtype == np.float64 and X.flags.c_contiguous

    def controls(self, U: np.ndarray) -> np.ndarray:
        """``U - u_ref`` (``U`` itself without a reference), what the control term weighs."""
        return U if self.u_ref is None else U - self.u_ref

    def errors(self, X: np.ndarray) -> np.ndarray:
        """Tangent errors ``X[k] (-) x_goal``, (K, 2nv)."""
        return self.manifold.difference_batch(self.x_goal, X)

    def _weighted(self, E: np.ndarray) -> np.ndarray:
        return E * self._Q_diag if self._Q_diag is not None else E @ self.Q

    def running(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """``l(x_k, u_k)`` of every row, (K,)."""
        E = self.errors(X)
        out = 0.5 * np.einsum("ki,ki->k", E, self._weighted(E))
        if self.R_u is not None and U is not None:
            D = self.controls(U)
            out += 0.5 * np.einsum("ki,ij,kj->k", D, self.R_u, D)
        if self.wall is not None:
            out += self.wall.evaluate(X)[0]
        return out

    def total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        """``J`` of a trajectory ``X`` (N+1, nx) under ``U`` (N, nu)."""
        if self._use_native(X):
            J = self._state_cost(X, dt, None)
            if self.R_u is not None:
                D = self.controls(U)
                J += 0.5 * dt * float(np.einsum("ki,ij,kj->", D, self.R_u, D))
            return J + self._wall_total(X, dt)
        E = self.errors(X)
        run = 0.5 * float(np.einsum("ki,ki->", E[:-1], self._weighted(E[:-1])))
        if self.R_u is not None:
            D = self.controls(U)
            run += 0.5 * float(np.einsum("ki,ij,kj->", D, self.R_u, D))
        eN = E[-1]
        return dt * run + 0.5 * float(eN @ self.P @ eN) + self._wall_total(X, dt)

    def checks_finite_states(self, X: np.ndarray) -> bool:
        """Whether :meth:`total` of ``X`` is itself ``inf`` when ``X`` is not finite (the compiled
        cost checks the states), so a caller need not check ``X`` first."""
        return self._use_native(X)

    def native_state_cost_args(self) -> tuple | None:
        """The arguments of the compiled state cost after ``(model, X)`` and ``dt`` are set
        apart: ``(x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v)``; ``None`` without the
        compiled module, or with a control cost ``R_u`` or a wall (which the open rollout's compiled
        passes omit)."""
        if self._native is None or self.R_u is not None or self.wall is not None:
            return None
        return self._state_args()

    def native_cost_args(self) -> tuple | None:
        """``(state_args, R_u, u_ref, wall)`` for a compiled pass that charges every term itself:
        the state terms' tuple ``(x_goal, Q, P, diag, flat, lin_q, lin_v, so2_q, so2_v)``, ``R_u``
        (nu, nu) (zeros without one), ``u_ref`` (nu,) (zeros without one) and the wall's
        :meth:`~nvc_pin.ocp.limit_wall.LimitWall.native_args` (empty without one); ``None`` without
        the compiled module."""
        if self._native is None:
            return None
        nu = self.robot.nu
        R_u = np.zeros((nu, nu)) if self.R_u is None else self.R_u
        u_ref = np.zeros(nu) if self.u_ref is None else self.u_ref
        wall = LimitWall.none_args() if self.wall is None else self.wall.native_args()
        return self._state_args(), R_u, u_ref, wall

    def total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        """``(J, Gx, Gu)``: ``Gx[k] = dJ/dx_k`` on the tangent space (N+1, 2nv) holding
        ``dt grad l`` for ``k < N`` and ``grad m`` at ``N``; ``Gu[k] = dt R_u (u_k - u_ref)`` or ``None``."""
        if self._use_native(X):
            Gx = np.empty((X.shape[0], self.robot.ndx))
            J = self._state_cost(X, dt, Gx)
            Gu = None
            if self.R_u is not None:
                D = self.controls(U)
                RU = D @ self.R_u
                J += 0.5 * dt * float(np.einsum("ki,ki->", D, RU))
                Gu = dt * RU
            return J + self._wall_total(X, dt, Gx), Gx, Gu
        E = self.errors(X)
        WE = self._weighted(E[:-1])
        J = 0.5 * dt * float(np.einsum("ki,ki->", E[:-1], WE))
        Gx = np.empty_like(E)
        np.multiply(WE, dt, out=Gx[:-1])
        Gx[-1] = self.P @ E[-1]
        J += 0.5 * float(E[-1] @ Gx[-1])
        Gu = None
        if self.R_u is not None:
            D = self.controls(U)
            RU = D @ self.R_u
            J += 0.5 * dt * float(np.einsum("ki,ki->", D, RU))
            Gu = dt * RU
        Jac = self.manifold.difference_jacobian_batch(self.x_goal, X)
        if Jac is not None:
            Gx = np.einsum("kij,ki->kj", Jac, Gx)
        return J + self._wall_total(X, dt, Gx), Gx, Gu
