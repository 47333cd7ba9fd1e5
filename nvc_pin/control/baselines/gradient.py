"""Steepest descent (14) and conjugate gradient on the control trajectory (Section IV).

Both use the problem's exact discrete gradient ``g_k = dJ/du_k = F_u[k]^T rho_{k+1} (+ dt R_u u_k)``,
i.e. (14) ``w = -R v - h^T rho`` per unit time with the cost's own control weight ``R_u``:

* :class:`GradientDescent`: ``d = -g``;
* :class:`ConjugateGradient`: ``d = -g + beta d_prev`` with Polak-Ribiere
  ``beta = max(0, g^T (g - g_prev) / g_prev^T g_prev)`` or Fletcher-Reeves
  ``beta = g^T g / g_prev^T g_prev``; restarted with ``d = -g`` when ``d`` is not a descent
  direction. Across control steps the previous gradient and direction are shifted with the
  plan (last entry repeated), so the conjugacy carries over the receding horizon.

The step: ``u = clip(v + s k^beta d / max|d|)``, the same backtracking and clipping as
Algorithm I, where ``s`` [control units] is the largest change of the first trial.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...exceptions import InvalidParameter
from ...ocp.problem import ControlProblem
from ...validation import positive_float
from ..base import RecedingHorizonController, UpdateInfo, check_unit_interval
from ..loop_state import take
from ..status import UpdateStatus


class GradientDescent(RecedingHorizonController):
    """Steepest descent (14) as receding-horizon feedback.

    Args:
        problem: the finite-horizon problem.
        step: largest control change of the first line-search trial [control units], > 0;
            default a quarter of the widest control range (or 1 when unbounded).
        k: backtracking factor in (0, 1).
        max_backtracks: line-search reductions before giving up.
        dJ_min: required decrease [cost], >= 0.
        iterations: descent iterations per control step.
        u_min, u_max: limits (default the robot's).
    """

    name = "gd"

    def __init__(
        self,
        problem: ControlProblem,
        *,
        step: float | None = None,
        k: float = 0.3,
        max_backtracks: int = 8,
        dJ_min: float = 0.0,
        iterations: int = 1,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        U_init: npt.ArrayLike | None = None,
    ):
        self.k = check_unit_interval("k", k)
        if int(max_backtracks) != max_backtracks or max_backtracks < 0:
            raise InvalidParameter("max_backtracks", max_backtracks, "an integer >= 0")
        if int(iterations) != iterations or iterations < 1:
            raise InvalidParameter("iterations", iterations, "an integer >= 1")
        self.max_backtracks, self.iterations = int(max_backtracks), int(iterations)
        self.dJ_min = positive_float(dJ_min, "dJ_min", allow_zero=True)
        super().__init__(problem, u_min=u_min, u_max=u_max, U_init=U_init)
        if step is None:
            width = self.u_max - self.u_min
            width = width[np.isfinite(width)]
            step = 0.25 * float(width.max()) if width.size else 1.0
        self.step = positive_float(step, "step")

    def direction(self, gradient: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Search direction (N, nu): ``-gradient`` (steepest descent (14))."""
        return -gradient

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """``iterations`` line-searched descent steps from the default ``V``."""
        info = UpdateInfo()
        U = V
        lo, hi = self.u_min, self.u_max
        for it in range(self.iterations):
            sol = self.problem.evaluate_adjoint(x0, U)
            if it == 0:
                info.J_default = sol.J
            info.iterations = it + 1
            info.J = sol.J
            if not (np.isfinite(sol.J) and np.all(np.isfinite(sol.gradient))):
                info.status = UpdateStatus.NONFINITE
                return V, info
            d = self.direction(sol.gradient, U)
            scale = float(np.abs(d).max(initial=0.0))
            if scale == 0.0:
                info.status = UpdateStatus.CONVERGED
                break
            d_unit = d * (self.step / scale)
            Uc = U
            U_new, J_new, beta = self.line_search(
                x0, Uc, sol.J, lambda s, Uc=Uc, d=d_unit: np.clip(Uc + s * d, lo, hi), self.k, self.max_backtracks, self.dJ_min
            )
            info.J = J_new
            if beta < 0:
                info.status = UpdateStatus.NO_DECREASE if not info.accepted else UpdateStatus.OK
                break
            info.accepted, info.backtracks = True, beta
            U = U_new
        return U, info


class ConjugateGradient(GradientDescent):
    """Nonlinear conjugate gradient (Polak-Ribiere or Fletcher-Reeves) on the control trajectory.

    Args:
        formula: ``"pr"`` (Polak-Ribiere+, default) or ``"fr"`` (Fletcher-Reeves).
        Others as :class:`GradientDescent`.
    """

    name = "cg"

    def __init__(self, problem: ControlProblem, formula: str = "pr", **kw):
        if formula not in ("pr", "fr"):
            raise InvalidParameter("formula", formula, "'pr' (Polak-Ribiere) or 'fr' (Fletcher-Reeves)")
        self.formula = formula
        super().__init__(problem, **kw)

    def reset(self) -> None:
        super().reset()
        self._g_prev: np.ndarray | None = None
        self._d_prev: np.ndarray | None = None

    def shift(self) -> None:
        super().shift()
        for arr in (self._g_prev, self._d_prev):
            if arr is not None:
                arr[:-1] = arr[1:]

    def loop_memory(self) -> dict:
        """The plan and the last gradient and direction (absent before the first update)."""
        return {**super().loop_memory(), "g_prev": self._g_prev, "d_prev": self._d_prev}

    def recall_loop_memory(self, state: dict) -> None:
        shape = (self.problem.N, self.problem.robot.nu)
        g = take(state, "g_prev", shape, optional=True, owner="ConjugateGradient")
        d = take(state, "d_prev", shape, optional=True, owner="ConjugateGradient")
        if (g is None) != (d is None):
            raise InvalidParameter("ConjugateGradient state", "one of g_prev and d_prev", "both or neither")
        self._g_prev, self._d_prev = g, d
        super().recall_loop_memory(state)

    def direction(self, gradient: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``-g + beta d_prev`` (``-g`` on the first call and on restarts)."""
        g = gradient
        d = -g
        if self._g_prev is not None:
            gg = float(np.vdot(self._g_prev, self._g_prev))
            if gg > 0.0:
                if self.formula == "pr":
                    beta = max(0.0, float(np.vdot(g, g - self._g_prev)) / gg)
                else:
                    beta = float(np.vdot(g, g)) / gg
                cand = -g + beta * self._d_prev
                if float(np.vdot(cand, g)) < 0.0:
                    d = cand
        self._g_prev, self._d_prev = g.copy(), d.copy()
        return d
