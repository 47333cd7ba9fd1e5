"""The terminal LQR policy as the feedback rollout's appended step (``NVC(..., terminal_policy=...)``).

At every control step the receding horizon drops the plan's first step and appends one at the
end. By default :class:`~nvc_pin.control.NVC` appends a copy of the last control (and of the last
gain and nominal state). Near the goal that copy is a torque held at a state it was not computed
for: a light wrist accelerates at ``M^-1`` times the torque error, the plan's tail drifts, and the
terminal cost grows about as fast as eq. (8)'s few first-order iterations remove it. Measured with
the defaults of :func:`~nvc_pin.systems.reach.reach_problem` (``python benchmarks/bench_arms.py``, RK4
plant): with the copy 6 of 17 arms reach their goal, the others stall 0.02-0.06 rad away; with the
policy 17 of 17, to 5e-6 rad or better.

A :class:`TerminalPolicy` considers two appended steps: NVC's copy, and the step of the policy
whose cost-to-go is the terminal weight ``P`` (:func:`~nvc_pin.ocp.terminal_value.lqr_terminal_weight`),
``u = sat(u_goal + K_goal (x - x_goal))``. It keeps the one that adds less to ``J``:
``dt l(x_N, u) + m(F(x_N, u))``, one step of the problem's own cost. Near the goal that is the
policy (the horizon then ends the way ``P`` assumes); far from it, where the linear policy
saturates and its step can cost more, the copy (always appending the policy, 3 of 20 random Panda
goals 0.4-0.8 rad from its upright neutral posture diverge; with the choice, none). On the
pre-stabilised rollout ``u = sat(v + K (x - xbar))`` the policy's step is ``K = K_goal``,
``v = u_goal + K_goal (xbar_N - x_goal)``; the nominal end state is the model's step under the
chosen control.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter
from ..ocp.problem import ControlProblem


class TerminalPolicy:
    """The linear policy ``u = sat(u_goal + K_goal (x (-) x_goal))`` at the cost's goal.

    Args:
        problem: the problem (a flat robot; the goal is its cost's ``x_goal``).
        u_goal: the policy's control at the goal (nu,) [N m or N].
        K_goal: its gain (nu, 2nv) on the tangent error ``x (-) x_goal``.

    Raises:
        InvalidParameter: ``u_goal`` or ``K_goal`` of the wrong shape or not finite.
    """

    def __init__(self, problem: ControlProblem, u_goal: npt.ArrayLike, K_goal: npt.ArrayLike):
        robot = problem.robot
        u = np.asarray(u_goal, dtype=float)
        K = np.asarray(K_goal, dtype=float)
        if u.shape != (robot.nu,) or not np.all(np.isfinite(u)):
            raise InvalidParameter("u_goal", u.tolist(), f"{robot.nu} finite numbers")
        if K.shape != (robot.nu, robot.ndx) or not np.all(np.isfinite(K)):
            raise InvalidParameter("K_goal", K.shape, f"a finite ({robot.nu}, {robot.ndx}) gain")
        self.problem = problem
        self.u_goal, self.K_goal = u, K

    def append(self, plan: np.ndarray, K: np.ndarray, Xbar: np.ndarray, u_min: np.ndarray, u_max: np.ndarray) -> None:
        """After a shift: replace the appended step (``plan[-1]``, ``K[-1]``, ``Xbar[-1]``) by the policy's
        when that adds less to ``J`` than NVC's copy (whose nominal end state it then sets)."""
        cost = self.problem.cost_model
        x_end = Xbar[-2]
        e = cost.manifold.difference(cost.x_goal, x_end)
        u = np.minimum(np.maximum(self.u_goal + self.K_goal @ e, u_min), u_max)
        step = self.problem.discretization.step
        x_new = step(x_end, u)
        u_copy = plan[-1]
        x_copy = step(x_end, u_copy)
        if self._tail_cost(x_end, u_copy, x_copy) < self._tail_cost(x_end, u, x_new):
            Xbar[-1] = x_copy  # NVC's copy of the last step ends lower
            return
        plan[-1] = u
        K[-1] = self.K_goal
        Xbar[-1] = x_new

    def _tail_cost(self, x_end: np.ndarray, u: np.ndarray, x_new: np.ndarray) -> float:
        """What the appended step adds to ``J`` with its new terminal state: ``dt l(x_end, u) + m(x_new)``."""
        cost = self.problem.cost_model
        e = cost.manifold.difference(cost.x_goal, x_new)
        return self.problem.dt * float(cost.running(x_end[None], u[None])[0]) + 0.5 * float(e @ cost.P @ e)
