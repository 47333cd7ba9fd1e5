"""Single-action control (SAC), the paper's baseline [9], [12] (Section II-A, Fig. 1).

At each control step, from the default control ``v``:

1. one forward sweep with derivatives and the adjoint give ``J(v)`` and ``p_k = h^T rho``;
2. the optimal inserted control of (7) at every step,
   ``u2*_k = (Lambda_k + R)^-1 [Lambda_k v_k + p_k alpha_d]`` with ``Lambda_k = p_k p_k^T``,
   ``alpha_d = -gamma J(v)``, which is ``v_k + w_k`` of eq. (8);
3. the application time ``t_a``: the step where the mode insertion gradient (5)
   ``MIG_k = p_k^T (sat(u2*_k) - v_k)`` is most negative (after saturation, so the action that
   is applied is the one that is ranked); no action when ``MIG >= 0`` everywhere;
4. a line search on the action's duration ``lambda``: the constant action ``sat(u2*(t_a))``
   over ``[t_a - lambda/2, t_a + lambda/2]``, ``lambda`` halved while ``J`` does not decrease.

SAC's nominal control is ``u1 = 0`` [9]: by default (``nominal="zero"``) the default ``v`` is
zero except for what remains of the last accepted action, so actions do not accumulate into a
trajectory (``nominal="plan"`` keeps the whole shifted plan instead).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from ...exceptions import InvalidParameter
from ...ocp.problem import ControlProblem
from ...validation import as_positive_definite, positive_float
from ..base import RecedingHorizonController, UpdateInfo
from ..loop_state import take
from ..status import UpdateStatus


@dataclass
class SACUpdateInfo(UpdateInfo):
    """What one SAC cycle did: :class:`~nvc_pin.control.base.UpdateInfo` and the action's figures.

    Attributes:
        mig: the most negative mode insertion gradient (5) of the saturated action [cost/s]
            (``nan`` before one was computed); no action when it is ``>= 0``.
        t_a: the application time of that action from the start of the horizon [s].
        duration: the accepted action's duration ``lambda`` [s] (``nan`` when none was accepted).
    """

    mig: float = float("nan")
    t_a: float = float("nan")
    duration: float = float("nan")


class SAC(RecedingHorizonController):
    """Single-action control as receding-horizon feedback.

    Args:
        problem: the finite-horizon problem.
        R: metric of (7) (nu,) diagonal, (nu, nu) or scalar; positive definite.
        gamma: ``alpha_d = -gamma J(v)`` [1/s], > 0.
        duration: initial action duration ``lambda`` of the line search [s].
        max_backtracks: halvings of ``lambda`` before giving up (never below one step).
        nominal: ``"zero"`` (SAC's ``u1 = 0`` plus the remaining action) or ``"plan"``.
        u_min, u_max: limits (default the robot's).
    """

    name = "sac"

    def __init__(
        self,
        problem: ControlProblem,
        *,
        R: npt.ArrayLike = 0.2,
        gamma: float = 0.003,
        duration: float = 0.1,
        max_backtracks: int = 8,
        nominal: Literal["zero", "plan"] = "zero",
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        U_init: npt.ArrayLike | None = None,
    ):
        nu = problem.robot.nu
        self.R = as_positive_definite(R, nu, "R")
        self.R_inv = np.linalg.inv(self.R)
        self.gamma = positive_float(gamma, "gamma")
        self.duration = positive_float(duration, "duration")
        if int(max_backtracks) != max_backtracks or max_backtracks < 0:
            raise InvalidParameter("max_backtracks", max_backtracks, "an integer >= 0")
        self.max_backtracks = int(max_backtracks)
        if nominal not in ("zero", "plan"):
            raise InvalidParameter("nominal", nominal, "'zero' (SAC's u1 = 0) or 'plan' (shifted plan)")
        self.nominal = nominal
        super().__init__(problem, u_min=u_min, u_max=u_max, U_init=U_init)

    def reset(self) -> None:
        super().reset()
        self._action: tuple[int, int] | None = None  # [start, end) of the last action in plan indices

    def shift(self) -> None:
        super().shift()
        if self._action is not None:
            a, b = self._action[0] - 1, self._action[1] - 1
            self._action = (max(a, 0), b) if b > 0 else None

    def loop_memory(self) -> dict:
        """The plan and the last action's ``[start, end)`` plan indices (absent when none is active)."""
        return {**super().loop_memory(), "action": self._action}

    def recall_loop_memory(self, state: dict) -> None:
        action = take(state, "action", (2,), optional=True, owner="SAC")
        if action is not None:
            a, b = (int(i) for i in action)
            if not (a == action[0] and b == action[1] and 0 <= a < b <= self.problem.N):
                raise InvalidParameter("SAC state 'action'", action.tolist(),
                                       f"two integers 0 <= start < end <= {self.problem.N}")
            action = (a, b)
        self._action = action
        super().recall_loop_memory(state)

    # ------------------------------------------------------------------ (7)
    def optimal_action(self, p: np.ndarray, V: np.ndarray, J: float) -> np.ndarray:
        """``u2*`` (N, nu) of (7): ``(Lambda + R)^-1 [Lambda v + p alpha_d] = v + alpha_d (Lambda + R)^-1 p``."""
        alpha_d = -self.gamma * J
        Rp = p @ self.R_inv
        s = 1.0 + np.einsum("ki,ki->k", p, Rp)
        return V + (alpha_d / s)[:, None] * Rp

    def mode_insertion_gradient(self, p: np.ndarray, V: np.ndarray, U2: np.ndarray) -> np.ndarray:
        """Eq. (5) per step (N,): ``p_k^T (u2_k - v_k)`` [cost/s] (control-independent cost)."""
        return np.einsum("ki,ki->k", p, U2 - V)

    def default_control(self, V: np.ndarray) -> np.ndarray:
        """SAC's default: the nominal zero with the remainder of the last action, or the plan."""
        if self.nominal == "plan":
            return V
        V0 = np.zeros_like(V)
        if self._action is not None:
            a, b = self._action
            V0[a:b] = V[a:b]
        return np.clip(V0, self.u_min, self.u_max)

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, SACUpdateInfo]:
        """One SAC cycle (Fig. 1) from the default ``V``."""
        info = SACUpdateInfo()
        V = self.default_control(V)
        sol = self.problem.evaluate_adjoint(x0, V)
        info.J_default = info.J = sol.J
        info.iterations = 1
        if not (np.isfinite(sol.J) and np.all(np.isfinite(sol.p))):
            info.status = UpdateStatus.NONFINITE
            return V, info
        U2 = np.clip(self.optimal_action(sol.p, V, sol.J), self.u_min, self.u_max)
        mig = self.mode_insertion_gradient(sol.p, V, U2)
        ka = int(np.argmin(mig))
        info.mig, info.t_a = float(mig[ka]), ka * self.dt
        if not mig[ka] < 0.0:
            info.status = UpdateStatus.NO_DECREASE
            return V, info
        N = V.shape[0]
        steps = max(1, int(round(self.duration / self.dt)))
        for beta in range(self.max_backtracks + 1):
            a = max(0, ka - steps // 2)
            b = min(N, a + steps)
            U = V.copy()
            U[a:b] = U2[ka]
            J_u = self.problem.evaluate_cost(x0, U)
            if np.isfinite(J_u) and J_u < sol.J:
                info.accepted, info.backtracks, info.J = True, beta, J_u
                info.duration = (b - a) * self.dt
                self._action = (a, b)
                return U, info
            if steps == 1:
                break
            steps = max(1, steps // 2)
        info.status = UpdateStatus.NO_DECREASE
        return V, info
