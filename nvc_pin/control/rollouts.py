"""The rollouts NVC's update acts on, behind one interface (:class:`OpenRollout` here, and
:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`).

Algorithm I (:meth:`NVC.improve <nvc_pin.control.nvc.NVC.improve>`) needs three things of a
rollout, whatever it is:

* ``sensitivity(x0, V, trajectory=None)``: the cost ``J`` of the plan ``V`` from ``x0`` and its
  sensitivity ``p_k = (dJ/dv_k) / dt`` (the paper's ``h^T rho``), as a :class:`Sensitivity`
  (``trajectory``: the rollout of ``V`` when :meth:`cost` already made it);
* ``cost(x0, V, first)``: the trajectory of a line-search candidate and its ``J`` (``first``: the
  first candidate of a search, which a rollout may evaluate in a way that pays off when it is
  accepted);
* ``accept(V, trajectory)``: the plan to keep once the update is done (the rollout's memory,
  such as a nominal trajectory, follows it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exceptions import NativeUnavailable
from ..ocp.problem import ControlProblem


class Sensitivity(NamedTuple):
    """What eq. (8) needs at a plan: ``J``, ``p`` (N, nu), the rollout's ``trajectory`` (whatever
    :meth:`accept` takes back) and, when a compiled pass already computed them, ``step``: eq. (8)'s
    clipped update ``w`` (N, nu) and its first-order predicted decrease (eq. (12)), else ``None``."""

    J: float
    p: np.ndarray
    trajectory: object = None
    step: tuple[np.ndarray, float] | None = None


class PlanCost(NamedTuple):
    """A line-search candidate of the open rollout: its cost ``J``."""

    J: float


class OpenRollout:
    """The paper's rollout ``x[k+1] = F(x_k, v_k)`` of the problem's discretization.

    Args:
        problem: the finite-horizon problem.
        compiled_step: compute ``J``, the costates, ``p`` and eq. (8)'s ``w`` with
            ``alpha_d = -gamma J`` in one compiled pass
            (:meth:`~nvc_pin.ocp.problem.ControlProblem.evaluate_nvc_update`); else the
            problem's adjoint and the controller's Python eq. (8).
        R_inv: the metric's inverse (nu, nu); gamma: eq. (8)'s ``gamma`` [1/s]; u_min, u_max: the
            limits of the clipping (nu,). Used by the compiled pass only.
    """

    def __init__(self, problem: ControlProblem, compiled_step: bool, R_inv: np.ndarray, gamma: float,
                 u_min: np.ndarray, u_max: np.ndarray):
        self.problem = problem
        self.compiled_step = compiled_step
        self._R_inv, self._gamma, self._lo, self._hi = R_inv, gamma, u_min, u_max
        disc = problem.discretization
        #: evaluate a search's first candidate by a derivative sweep: when it is accepted (most steps)
        #: the next control step's sweep reuses it (the shift memo); not with the compiled pass by the
        #: generated step's vector-Jacobian products, which needs no derivative sweep
        self.speculate = bool(disc.shift_memo) and not (compiled_step and disc.uses_generated)

    def sensitivity(self, x0: np.ndarray, V: np.ndarray, trajectory: PlanCost | None = None) -> Sensitivity:
        """``J`` and ``p`` of the plan ``V`` (one derivative sweep and the discrete adjoint)."""
        p = self.problem
        if self.compiled_step:
            out = p.evaluate_nvc_update(x0, V, self._R_inv, self._gamma, self._lo, self._hi)
            if out is None:
                raise NativeUnavailable(f"the compiled NVC update cannot run: the cost "
                                        f"({type(p.cost_model).__name__}) has no compiled form now")
            J, sens, w, predicted = out
            return Sensitivity(J, sens, None, (w, predicted))
        sol = p.evaluate_adjoint(x0, V)
        return Sensitivity(sol.J, sol.p, None, None)

    def cost(self, x0: np.ndarray, V: np.ndarray, first: bool = False) -> PlanCost:
        """``J`` of the plan ``V`` (``inf`` when not finite)."""
        p = self.problem
        return PlanCost(p.evaluate_cost_by_sweep(x0, V) if (first and self.speculate) else p.evaluate_cost(x0, V))

    def accept(self, V: np.ndarray, trajectory) -> np.ndarray:
        """The plan to keep: ``V`` itself."""
        return V
