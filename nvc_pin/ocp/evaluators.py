"""How a :class:`~nvc_pin.ocp.problem.ControlProblem` evaluates its adjoint: one evaluator, chosen once.

Every evaluator is an :class:`AdjointEvaluator` (the interface :class:`~nvc_pin.ocp.problem.ControlProblem`
calls: :meth:`~AdjointEvaluator.adjoint`, :meth:`~AdjointEvaluator.nvc_update`). All three compute the
same numbers to rounding; they differ in where the loops run:

* :class:`PythonEvaluator` (``"python"``): the costates by LAPACK's banded solve or a Python
  loop (:class:`~nvc_pin.ocp.adjoint.CostateRecursion`), ``F_u^T rho`` by numpy. No compiled
  NVC update. Chosen when the discretization has no compiled sweeps (``backend="python"``,
  ``NVC_PIN_NATIVE=0``, no compiler, RK4).
* :class:`CompiledEvaluator` (``"compiled"``): the costates and ``F_u^T rho`` in one compiled
  pass over the derivative sweep's Jacobians (:mod:`nvc_pin.backends.native`), and NVC's update
  (cost, costates, ``p`` and eq. (8)'s ``w``) in another when the cost's compiled form exists.
* :class:`GeneratedVJPEvaluator` (``"generated"``, a :class:`CompiledEvaluator`): as the compiled
  one, but NVC's update takes the costates by the generated step's vector-Jacobian products
  (:mod:`nvc_pin.backends.generated`): a plain rollout, one reverse sweep per step, no ``F_x``
  (the paper's two vector ODEs).

:func:`choose_evaluator` picks one from the discretization's declared capabilities
(:attr:`~nvc_pin.dynamics.discretization_base.Discretization.native`,
:attr:`~nvc_pin.dynamics.discretization_base.Discretization.generated`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..dynamics.discretization_base import Discretization
from ..model.robot import Robot
from .adjoint import AdjointSolution, CostateRecursion
from .cost_base import Cost

#: the evaluators' names (``ControlProblem.backend``)
BACKENDS = ("python", "compiled", "generated")


class AdjointEvaluator(ABC):
    """How a :class:`~nvc_pin.ocp.problem.ControlProblem` evaluates its adjoint (see the module).

    The derivative sweep, the cost and :meth:`adjoint`'s bookkeeping are shared; a subclass says
    where the costate pass runs (:meth:`_costates_and_gradient`) and whether NVC's update has a
    compiled form (:meth:`nvc_update`).

    Args:
        robot: the robot; discretization: its step map; cost: the cost.
        N: steps of the horizon; dt: step [s].

    Attributes:
        name: the backend's name (one of :data:`BACKENDS`).
        native: the compiled module the costate passes use, or ``None``.
        costates: the :class:`~nvc_pin.ocp.adjoint.CostateRecursion` whose ``rho`` buffer
            (N+1, 2nv) every evaluation writes.
    """

    name: str

    def __init__(self, robot: Robot, discretization: Discretization, cost: Cost, N: int, dt: float):
        self.robot, self.discretization, self.cost, self.N, self.dt = robot, discretization, cost, N, dt
        self.native = self._native_module()
        self.costates = CostateRecursion(N, robot.ndx, self.native)

    @abstractmethod
    def _native_module(self):
        """The compiled module the costate passes use, or ``None``."""

    @property
    def by_vjp(self) -> bool:
        """Whether :meth:`nvc_update` computes the costates by vector-Jacobian products."""
        return False

    def adjoint(self, x0: np.ndarray, U: np.ndarray) -> AdjointSolution:
        """One derivative sweep from ``x0`` (nx,) under ``U`` (N, nu), the costates and ``dJ/dU``."""
        X, Fx, Fu = self.discretization.rollout_jacobians(x0, U)
        J, Gx, Gu = self.cost.total_and_gradients(X, U, self.dt)
        rho, grad = self._costates_and_gradient(Fx, Fu, Gx)
        p = grad / self.dt
        if Gu is not None:
            grad = grad + Gu
        if not (np.isfinite(J) and np.isfinite(grad).all()):
            J = float("inf")
        return AdjointSolution(J=float(J), X=X.copy(), rho=rho.copy(), gradient=grad, p=p)

    @abstractmethod
    def _costates_and_gradient(self, Fx: np.ndarray, Fu: np.ndarray, Gx: np.ndarray):
        """``(rho, F_u^T rho_{k+1})``: the costates (the :attr:`costates` buffer) and (N, nu)."""

    @abstractmethod
    def nvc_update(self, x0: np.ndarray, U: np.ndarray, R_inv: np.ndarray, gamma: float, lo: np.ndarray,
                   hi: np.ndarray):
        """NVC's compiled update (see :meth:`ControlProblem.evaluate_nvc_update
        <nvc_pin.ocp.problem.ControlProblem.evaluate_nvc_update>`): ``(J, p, w, predicted)``, or
        ``None`` when this evaluator has none for the cost."""


class PythonEvaluator(AdjointEvaluator):
    """The adjoint in numpy and LAPACK (see the module).

    Args: as :class:`AdjointEvaluator`.
    """

    name = "python"

    def _native_module(self):
        """``None``: no compiled module."""
        return None

    def _costates_and_gradient(self, Fx: np.ndarray, Fu: np.ndarray, Gx: np.ndarray):
        rho = self.costates.solve(Fx, Gx)
        return rho, np.einsum("kij,ki->kj", Fu, rho[1:])

    def nvc_update(self, x0: np.ndarray, U: np.ndarray, R_inv: np.ndarray, gamma: float, lo: np.ndarray,
                   hi: np.ndarray):
        """``None``: there is no compiled NVC update on this path."""
        return None


class CompiledEvaluator(AdjointEvaluator):
    """The costate passes of the compiled Euler sweeps over the derivative sweep's Jacobians (see the module).

    Args: as :class:`AdjointEvaluator`; ``discretization.native`` must be the compiled module.
    """

    name = "compiled"

    def __init__(self, robot: Robot, discretization: Discretization, cost: Cost, N: int, dt: float):
        super().__init__(robot, discretization, cost, N, dt)
        self._G: np.ndarray | None = None  # the cost gradient's buffer (N+1, 2nv) of nvc_update

    def _native_module(self):
        """The discretization's compiled sweeps."""
        return self.discretization.native

    def _costates_and_gradient(self, Fx: np.ndarray, Fu: np.ndarray, Gx: np.ndarray):
        n, nu = Fx.shape[1], Fu.shape[2]
        rho, grad = self.costates.rho, np.empty((self.N, nu))
        self.native.costates_gradient(Fx.reshape(-1, n), Fu.reshape(-1, nu), np.ascontiguousarray(Gx), rho, grad)
        return rho, grad

    def _update_buffers(self):
        """``(G, p, w)``: the gradient buffer (made once) and fresh ``p``, ``w`` (N, nu)."""
        if self._G is None:
            self._G = np.empty((self.N + 1, self.robot.ndx))
        nu = self.robot.nu
        return self._G, np.empty((self.N, nu)), np.empty((self.N, nu))

    def nvc_update(self, x0: np.ndarray, U: np.ndarray, R_inv: np.ndarray, gamma: float, lo: np.ndarray,
                   hi: np.ndarray):
        """NVC's update in one compiled pass after the derivative sweep; ``None`` when the cost has no
        compiled form (:meth:`~nvc_pin.ocp.cost_base.Cost.native_state_cost_args`)."""
        args = self.cost.native_state_cost_args()
        if args is None:
            return None
        G, p, w = self._update_buffers()
        X, Fx, Fu = self.discretization.rollout_jacobians(x0, U)
        n, nu = Fx.shape[1], self.robot.nu
        J, predicted = self.native.adjoint_update(self.robot.model, X, Fx.reshape(-1, n), Fu.reshape(-1, nu), args,
                                                  self.dt, G, self.costates.rho, p, R_inv, gamma, U, lo, hi, w)
        return float(J), p, w, float(predicted)


class GeneratedVJPEvaluator(CompiledEvaluator):
    """As :class:`CompiledEvaluator`, with NVC's update by the generated step's vector-Jacobian products.

    Args: as :class:`CompiledEvaluator`; ``discretization.generated`` must be the generated step.
    """

    name = "generated"

    @property
    def by_vjp(self) -> bool:
        """Whether :meth:`nvc_update` computes the costates by vector-Jacobian products: when the
        cost has a compiled form."""
        return self.cost.native_state_cost_args() is not None

    def nvc_update(self, x0: np.ndarray, U: np.ndarray, R_inv: np.ndarray, gamma: float, lo: np.ndarray,
                   hi: np.ndarray):
        """NVC's update without Jacobians: a rollout, then one generated vector-Jacobian product per
        step; ``None`` when the cost has no compiled form."""
        args = self.cost.native_state_cost_args()
        if args is None:
            return None
        G, p, w = self._update_buffers()
        disc = self.discretization
        X = disc.rollout(x0, U)
        dyn = (disc.generated.vjp, disc.buffers(self.N).tau, disc.B)  # tau: the rollout's B u
        J, predicted = self.native.adjoint_update_vjp(self.robot.model, X, dyn, args, self.dt, G, self.costates.rho, p,
                                                      R_inv, gamma, U, lo, hi, w)
        return float(J), p, w, float(predicted)


def choose_evaluator(robot: Robot, discretization: Discretization, cost: Cost, N: int, dt: float) -> AdjointEvaluator:
    """The evaluator that the discretization's capabilities allow: ``"generated"`` with the compiled
    sweeps and the generated step, ``"compiled"`` with the compiled sweeps alone, else ``"python"``."""
    if discretization.native is None:
        return PythonEvaluator(robot, discretization, cost, N, dt)
    if discretization.generated is not None:
        return GeneratedVJPEvaluator(robot, discretization, cost, N, dt)
    return CompiledEvaluator(robot, discretization, cost, N, dt)
