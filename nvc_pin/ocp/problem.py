"""The finite-horizon optimal control problem and its exact discrete adjoint.

Discretizing (2) on ``N`` steps of ``dt`` and differentiating the discretization exactly:

.. math::
    \\rho_N = \\nabla m(x_N),\\qquad \\rho_k = F_x[k]^T \\rho_{k+1} + dt\\,\\nabla l(x_k),\\qquad
    \\frac{\\partial J}{\\partial u_k} = F_u[k]^T \\rho_{k+1} \\;(+\\, dt R_u u_k).

The paper's ``h^T rho`` at step ``k`` is ``p_k = F_u[k]^T rho_{k+1} / dt`` and the mode
insertion gradient (5) of an inserted control ``u_ins`` is ``p_k^T (u_ins - v_k)`` (plus
the change of running cost when the cost depends on ``u``). The gradient equals the finite
difference of :meth:`ControlProblem.cost`, the number the line search compares.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from ..dynamics.discretization import make_discretization
from ..dynamics.discretization_base import Discretization
from ..exceptions import InvalidParameter
from ..model.robot import Robot
from ..validation import as_array, positive_float
from .adjoint import AdjointSolution, CostateRecursion
from .cost_base import Cost
from .evaluators import AdjointEvaluator, choose_evaluator

__all__ = ["AdjointSolution", "ControlProblem", "CostateRecursion"]


class ControlProblem:
    """``min_U J(x0, U)`` over a horizon of ``N = horizon / dt`` steps.

    Args:
        robot: the robot (its actuation and limits).
        cost: a :class:`~nvc_pin.ocp.cost_base.Cost` of the same robot, e.g. a
            :class:`~nvc_pin.ocp.cost.QuadraticCost`.
        horizon: ``T`` [s].
        dt: step [s]; ``horizon / dt`` must be a whole number.
        scheme: ``"euler"`` (semi-implicit, default) or ``"rk4"``; or pass ``discretization``.
        discretization: the step map to use instead of one made from ``scheme`` and ``generated``.
        generated: ``"euler"`` only: the model's generated step (``False``, ``"auto"`` or
            ``True``, see :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`); with it NVC's
            compiled update computes the costates by vector-Jacobian products, without ``F_x``.

    Attributes:
        N: steps of the horizon; discretization: the step map; cost_model: the cost.
        evaluator: how the adjoint is evaluated (:mod:`nvc_pin.ocp.evaluators`), chosen once from
            the discretization's capabilities; :attr:`backend` names it.

    Raises:
        InvalidParameter: a cost that is not a :class:`~nvc_pin.ocp.cost_base.Cost` or is of another
            robot, a horizon that is not a whole number of steps, a bad ``dt`` or ``scheme``.
    """

    def __init__(
        self,
        robot: Robot,
        cost: Cost,
        horizon: float,
        dt: float,
        *,
        scheme: Literal["euler", "rk4"] = "euler",
        discretization: Discretization | None = None,
        generated: bool | Literal["auto"] = False,
    ):
        self.robot = robot
        if not isinstance(cost, Cost):
            raise InvalidParameter("cost", f"a {type(cost).__name__}",
                                   "a nvc_pin.ocp.Cost (subclass it and define total and total_and_gradients)")
        other = cost.robot
        if (other.nq, other.nv, other.nu) != (robot.nq, robot.nv, robot.nu):
            raise InvalidParameter(
                "cost",
                f"a cost of robot {other.name!r} (nq={other.nq}, nv={other.nv}, nu={other.nu})",
                f"a cost of robot {robot.name!r} (nq={robot.nq}, nv={robot.nv}, nu={robot.nu})",
            )
        self.cost_model = cost
        self.horizon = positive_float(horizon, "horizon")
        self.dt = positive_float(dt, "dt")
        n = self.horizon / self.dt
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
            raise InvalidParameter("horizon / dt", n, "a whole number of steps >= 1")
        self.N = int(round(n))
        self.discretization = discretization or make_discretization(robot, self.dt, scheme, generated=generated)
        self.evaluator: AdjointEvaluator = choose_evaluator(robot, self.discretization, cost, self.N, self.dt)

    @property
    def backend(self) -> str:
        """Where the adjoint's loops run: ``"python"``, ``"compiled"`` or ``"generated"``
        (:mod:`nvc_pin.ocp.evaluators`)."""
        return self.evaluator.name

    @property
    def costates(self) -> CostateRecursion:
        """The costate recursion; its ``rho`` (N+1, 2nv) holds the costates of the last evaluation."""
        return self.evaluator.costates

    # ----------------------------------------------------------- validation
    def check_x0(self, x0: npt.ArrayLike) -> np.ndarray:
        """A valid initial state (nq+nv,)."""
        return self.robot.validate_state(x0, "x0")

    def check_controls(self, U: npt.ArrayLike, what: str = "U") -> np.ndarray:
        """A finite control sequence (N, nu)."""
        return as_array(U, (self.N, self.robot.nu), what)

    # ------------------------------------------------------------- queries
    def rollout(self, x0: npt.ArrayLike, U: npt.ArrayLike) -> np.ndarray:
        """States (N+1, nq+nv) from ``x0`` under ``U`` (N, nu); a fresh array."""
        return self.discretization.rollout(self.check_x0(x0), self.check_controls(U)).copy()

    def cost(self, x0: npt.ArrayLike, U: npt.ArrayLike) -> float:
        """``J(x0, U)``; ``inf`` when the rollout is not finite."""
        return self.evaluate_cost(self.check_x0(x0), self.check_controls(U))

    def value_and_gradient(self, x0: npt.ArrayLike, U: npt.ArrayLike) -> tuple[float, np.ndarray]:
        """``(J, dJ/dU)`` with the gradient (N, nu) from the discrete adjoint."""
        sol = self.adjoint(x0, U)
        return sol.J, sol.gradient

    def adjoint(self, x0: npt.ArrayLike, U: npt.ArrayLike) -> AdjointSolution:
        """One forward sweep with derivatives and the backward costate recursion."""
        return self.evaluate_adjoint(self.check_x0(x0), self.check_controls(U))

    def mode_insertion_gradient(self, x0: npt.ArrayLike, V: npt.ArrayLike, U_ins: npt.ArrayLike) -> np.ndarray:
        """Eq. (5) along the trajectory of the default ``V``: ``dJ/dlambda`` at each step (N,)
        for inserting ``U_ins`` (N, nu) (or one (nu,) control for all steps) [cost/s]."""
        V = self.check_controls(V, "V")
        U_ins = np.broadcast_to(np.asarray(U_ins, dtype=float), V.shape)
        U_ins = self.check_controls(U_ins, "U_ins")
        sol = self.evaluate_adjoint(self.check_x0(x0), V)
        mig = np.einsum("ki,ki->k", sol.p, U_ins - V)
        c = self.cost_model
        if c.R_u is not None:
            mig += c.running(sol.X[:-1], U_ins) - c.running(sol.X[:-1], V)
        return mig

    # ------------------------------------------------ the controllers' hot path
    # No input checks (the public cost / adjoint above check theirs): x0 (nx,) and U (N, nu)
    # float arrays that the caller already validated.
    def trajectory_cost(self, X: np.ndarray, U: np.ndarray) -> float:
        """``J`` of a trajectory, ``inf`` when ``X`` or ``J`` is not finite."""
        if not self.cost_model.checks_finite_states(X) and not np.isfinite(X).all():
            return float("inf")
        J = self.cost_model.total(X, U, self.dt)
        return J if np.isfinite(J) else float("inf")

    def evaluate_cost(self, x0: np.ndarray, U: np.ndarray) -> float:
        """``J`` of the rollout of ``U`` from ``x0`` (``inf`` when not finite)."""
        return self.trajectory_cost(self.discretization.rollout(x0, U), U)

    def evaluate_cost_by_sweep(self, x0: np.ndarray, U: np.ndarray) -> float:
        """``J`` from a derivative sweep: dearer than :meth:`evaluate_cost`, but when ``U`` becomes
        the plan, the next control step's sweep reuses it (the shift memo)."""
        return self.trajectory_cost(self.discretization.rollout_jacobians(x0, U)[0], U)

    def evaluate_nvc_update(self, x0: np.ndarray, U: np.ndarray, R_inv: np.ndarray, gamma: float, lo: np.ndarray,
                            hi: np.ndarray):
        """NVC's update in one compiled pass after the derivative sweep: the cost, the costates,
        ``p`` and eq. (8)'s ``w`` with ``alpha_d = -gamma J``, and the first-order decrease of
        the clipped full step (eq. (12)); the arithmetic of :meth:`evaluate_adjoint` and
        :meth:`NVC.direction <nvc_pin.control.nvc.NVC.direction>`. Returns
        ``(J, p, w, predicted)`` (``p`` and ``w`` fresh (N, nu) arrays; ``J = inf`` when
        anything is not finite), or ``None`` when the compiled pieces are not all there (no
        compiled module, a control cost ``R_u``, another cost model); then use :meth:`evaluate_adjoint`."""
        return self.evaluator.nvc_update(x0, U, R_inv, gamma, lo, hi)

    @property
    def adjoint_by_vjp(self) -> bool:
        """Whether :meth:`evaluate_nvc_update` computes the costates by the generated step's
        vector-Jacobian products (no ``F_x``, no derivative sweep; :mod:`nvc_pin.backends.generated`)
        rather than from the derivative sweep's Jacobians."""
        return self.evaluator.by_vjp

    def evaluate_adjoint(self, x0: np.ndarray, U: np.ndarray) -> AdjointSolution:
        """:meth:`adjoint` without input checks: ``x0`` (nx,) and ``U`` (N, nu) already valid."""
        return self.evaluator.adjoint(x0, U)
