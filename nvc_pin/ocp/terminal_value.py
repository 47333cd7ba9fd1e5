"""A stabilising terminal value: the discrete LQR cost-to-go at the goal as the terminal weight ``P``.

A finite horizon ``T`` sees only part of the future; on an unstable equilibrium (the upright
cart-pole) a plan that ends near the goal but moving away from it looks cheap. With
``m(x_N) = 1/2 e_N^T P e_N`` and ``P`` the solution of the discrete algebraic Riccati equation of the
step linearised at the goal,

.. math::
    P = dt\\,Q + A^T P A - A^T P B (dt\\,R + B^T P B)^{-1} B^T P A,\\qquad A = F_x, B = F_u,

the terminal cost is the infinite-horizon cost of the LQR that would take over at ``T``: the
horizon's cost then approximates the whole future, and short horizons suffice.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_discrete_are

from ..dynamics.discretization_base import Discretization
from ..exceptions import InvalidParameter
from ..validation import as_positive_definite, as_weight_matrix


def lqr_terminal_weight(discretization: Discretization, x_goal: npt.ArrayLike, Q: npt.ArrayLike, R: npt.ArrayLike, *,
                        u_goal: npt.ArrayLike | None = None) -> np.ndarray:
    """``P`` (2nv, 2nv) of the discrete LQR at ``(x_goal, u_goal)`` for the running weights ``Q``
    [cost/(unit^2 s)] and ``R`` [cost/(unit u^2 s)] (both multiplied by the step ``dt``).

    Raises:
        InvalidParameter: the Riccati equation has no stabilising solution at this goal (the
            linearisation is not stabilisable through the actuated joints, or ``Q`` is not
            detectable), or the weights are not valid.
    """
    robot = discretization.robot
    xg = robot.validate_state(x_goal, "x_goal")
    ug = np.zeros(robot.nu) if u_goal is None else np.asarray(u_goal, dtype=float).reshape(robot.nu)
    Qm = as_weight_matrix(Q, robot.ndx, "Q")
    Rm = as_positive_definite(R, robot.nu, "R")
    _, A, B = discretization.step_jacobians(xg, ug)
    dt = discretization.dt
    try:
        P = solve_discrete_are(A, B, dt * Qm, dt * Rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InvalidParameter("terminal value", "the discrete LQR at the goal",
                               f"a goal whose linearisation is stabilisable ({exc})") from None
    if not np.all(np.isfinite(P)):
        raise InvalidParameter("terminal value", "a non-finite Riccati solution", "a stabilisable goal")
    return 0.5 * (P + P.T)
