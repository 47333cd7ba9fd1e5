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

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_banded

from ..dynamics.discretization import Discretization, make_discretization
from ..exceptions import InvalidParameter
from ..model.robot import Robot
from ..validation import as_array, positive_float
from .cost import QuadraticCost


@dataclass
class AdjointSolution:
    """Everything one derivative sweep gives.

    Attributes:
        J: cost of the default control.
        X: states (N+1, nx).
        rho: costates on the tangent space (N+1, 2nv), ``rho[k] = dJ/dx_k``.
        gradient: ``dJ/dU`` (N, nu).
        p: ``h^T rho`` of the paper, ``F_u[k]^T rho[k+1] / dt`` (N, nu) [cost/(s unit u)].
    """

    J: float
    X: np.ndarray
    rho: np.ndarray
    gradient: np.ndarray
    p: np.ndarray


class CostateRecursion:
    """Solves ``rho_N = g_N``, ``rho_k = F_x[k]^T rho_{k+1} + g_k`` for all ``k``.

    For small tangent dimensions the recursion is one upper-triangular banded linear
    system (unit diagonal, ``-F_x[k]^T`` on the block above it) solved by LAPACK in one
    call, which beats a Python loop over ``N`` matrix-vector products; larger models use
    the loop.
    """

    BANDED_MAX_NDX = 12

    def __init__(self, N: int, ndx: int, native=None):
        self.N, self.n = N, ndx
        self.native = native  # the compiled recursion (nvc_pin.backends.native), when available
        self.banded = native is None and ndx <= self.BANDED_MAX_NDX
        #: the costates' buffer (N+1, ndx): every solve writes it (compiled passes too)
        self.rho = np.zeros((N + 1, ndx))
        if self.banded:
            n = ndx
            self.upper = 2 * n - 1
            K, Ir, Jc = np.meshgrid(np.arange(N), np.arange(n), np.arange(n), indexing="ij")
            rows = K * n + Ir
            self._cols = (K + 1) * n + Jc
            self._band = self.upper + rows - self._cols
            self._ab = np.zeros((self.upper + 1, (N + 1) * n))
            self._ab[self.upper] = 1.0

    def solve(self, Fx: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Costates (N+1, ndx), an internal buffer."""
        if self.native is not None:
            self.native.costates(Fx.reshape(self.N * self.n, self.n), np.ascontiguousarray(G), self.rho)
            return self.rho
        if self.banded:
            self._ab[self._band, self._cols] = -Fx.transpose(0, 2, 1)
            sol = solve_banded((0, self.upper), self._ab, G.reshape(-1), check_finite=False)
            self.rho[:] = sol.reshape(self.N + 1, self.n)
            return self.rho
        rho = self.rho
        rho[-1] = G[-1]
        for k in range(self.N - 1, -1, -1):
            rho[k] = Fx[k].T @ rho[k + 1] + G[k]
        return rho


class ControlProblem:
    """``min_U J(x0, U)`` over a horizon of ``N = horizon / dt`` steps.

    Args:
        robot: the robot (its actuation and limits).
        cost: a :class:`QuadraticCost` (or anything with ``total`` and ``total_and_gradients``).
        horizon: ``T`` [s].
        dt: step [s]; ``horizon / dt`` must be a whole number.
        scheme: ``"euler"`` (semi-implicit, default) or ``"rk4"``; or pass ``discretization``.
        generated: ``"euler"`` only: the model's generated step (``False``, ``"auto"`` or
            ``True``, see :class:`~nvc_pin.dynamics.discretization.SemiImplicitEuler`); with it NVC's
            compiled update computes the costates by vector-Jacobian products, without ``F_x``.
    """

    def __init__(
        self,
        robot: Robot,
        cost: QuadraticCost,
        horizon: float,
        dt: float,
        scheme: str = "euler",
        discretization: Discretization | None = None,
        generated: bool | str = False,
    ):
        self.robot = robot
        other = getattr(cost, "robot", robot)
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
        self._costates = CostateRecursion(
            self.N, robot.ndx, self.discretization.native
        )
        self._G = None  # cost gradient buffer of evaluate_nvc_update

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
        if getattr(c, "R_u", None) is not None:
            mig += c.running(sol.X[:-1], U_ins) - c.running(sol.X[:-1], V)
        return mig

    # ------------------------------------------------ the controllers' hot path
    # No input checks (the public cost / adjoint above check theirs): x0 (nx,) and U (N, nu)
    # float arrays that the caller already validated.
    def trajectory_cost(self, X: np.ndarray, U: np.ndarray) -> float:
        """``J`` of a trajectory, ``inf`` when ``X`` or ``J`` is not finite."""
        checks = getattr(self.cost_model, "checks_finite_states", None)  # QuadraticCost's compiled cost does
        if not (checks is not None and checks(X)) and not np.isfinite(X).all():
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
        native = self._costates.native
        args = getattr(self.cost_model, "native_state_cost_args", lambda: None)()
        if native is None or args is None:
            return None
        disc = self.discretization
        nu = self.robot.nu
        if self._G is None:
            self._G = np.empty((self.N + 1, self.robot.ndx))
        p, w = np.empty((self.N, nu)), np.empty((self.N, nu))
        if disc.generated is not None:  # adjoint_by_vjp (native and args checked above)
            # no Jacobians: a rollout, then one generated vector-Jacobian product per step
            X = disc.rollout(x0, U)
            dyn = (disc.generated.vjp, disc.buffers(self.N).tau, disc.B)  # tau: the rollout's B u
            J, predicted = native.adjoint_update_vjp(self.robot.model, X, dyn, args, self.dt, self._G,
                                                     self._costates.rho, p, R_inv, gamma, U, lo, hi, w)
            return float(J), p, w, float(predicted)
        X, Fx, Fu = disc.rollout_jacobians(x0, U)
        n = Fx.shape[1]
        J, predicted = native.adjoint_update(self.robot.model, X, Fx.reshape(-1, n), Fu.reshape(-1, nu), args, self.dt,
                                             self._G, self._costates.rho, p, R_inv, gamma, U, lo, hi, w)
        return float(J), p, w, float(predicted)

    @property
    def adjoint_by_vjp(self) -> bool:
        """Whether :meth:`evaluate_nvc_update` computes the costates by the generated step's
        vector-Jacobian products (no ``F_x``, no derivative sweep; :mod:`nvc_pin.backends.generated`)
        rather than from the derivative sweep's Jacobians."""
        return (self.discretization.generated is not None and self._costates.native is not None
                and getattr(self.cost_model, "native_state_cost_args", lambda: None)() is not None)

    def evaluate_adjoint(self, x0: np.ndarray, U: np.ndarray) -> AdjointSolution:
        X, Fx, Fu = self.discretization.rollout_jacobians(x0, U)
        J, Gx, Gu = self.cost_model.total_and_gradients(X, U, self.dt)
        native = self._costates.native
        if native is not None:  # costates and F_u^T rho in one compiled pass
            n, nu = Fx.shape[1], Fu.shape[2]
            rho, grad = self._costates.rho, np.empty((self.N, nu))
            native.costates_gradient(Fx.reshape(-1, n), Fu.reshape(-1, nu), np.ascontiguousarray(Gx), rho, grad)
        else:
            rho = self._costates.solve(Fx, Gx)
            grad = np.einsum("kij,ki->kj", Fu, rho[1:])
        p = grad / self.dt
        if Gu is not None:
            grad = grad + Gu
        if not (np.isfinite(J) and np.isfinite(grad).all()):
            J = float("inf")
        return AdjointSolution(J=float(J), X=X.copy(), rho=rho.copy(), gradient=grad, p=p)
