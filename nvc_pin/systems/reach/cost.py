"""The reach's cost: :class:`~nvc_pin.ocp.cost.QuadraticCost` with a control reference and a soft limit wall.

.. math::
    l(x, u) = \\tfrac12 e^T Q e + \\tfrac12 (u - u_{ref})^T R_u (u - u_{ref})
              + \\tfrac12 w \\sum_j \\big(\\max(0, q_j - b_j^+)^2 + \\max(0, b_j^- - q_j)^2\\big),

``m(x_N) = 1/2 e_N^T P e_N`` plus the same wall term. ``u_ref`` is the goal's gravity torque, so
holding the arm at the goal costs nothing (the goal is the optimum, not a sagging compromise).
The wall (:class:`~nvc_pin.ocp.limit_wall.LimitWall`) starts at ``b^- = lower + margin / 2`` and
``b^+ = upper - margin / 2`` (the goal makers keep a whole margin,
:attr:`~nvc_pin.systems.reach.postures.BoundedJoint.margin`), so it is zero at and near such a goal
and leaves the terminal LQR weight exact there. Every term is one of
:class:`~nvc_pin.ocp.cost.QuadraticCost`'s, so the compiled NVC update computes this cost too.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...model.robot import Robot
from ...ocp.cost import QuadraticCost
from ...ocp.limit_wall import LimitWall
from ...validation import positive_float
from .postures import bounded_joints, joint_scales


def limit_wall(robot: Robot, limit_weight: float) -> LimitWall | None:
    """The reach's wall on every bounded joint, a half margin inside its limits, weighted
    ``limit_weight`` per joint scale squared (:func:`~nvc_pin.systems.reach.postures.joint_scales`);
    ``None`` for a zero weight or no bounded joint."""
    joints = bounded_joints(robot) if limit_weight > 0 else []
    if not joints:
        return None
    scale = joint_scales(robot)
    iv = np.array([b.idx_v for b in joints], dtype=int)
    return LimitWall(robot, [b.idx_q for b in joints], iv, [b.lower + 0.5 * b.margin for b in joints],
                     [b.upper - 0.5 * b.margin for b in joints], limit_weight / scale[iv] ** 2)


class ReachCost(QuadraticCost):
    """Quadratic cost with ``u - u_ref`` in the control term and a soft wall at the position limits.

    Args:
        robot, Q, x_goal, P, R_u, u_ref: as :class:`~nvc_pin.ocp.cost.QuadraticCost`.
        limit_weight: ``w`` of the wall [1/(rad^2 s)] (prismatic joints per
            :data:`~nvc_pin.systems.reach.postures.PRISMATIC_SCALE` m); 0 turns it off.
    """

    def __init__(self, robot: Robot, Q: npt.ArrayLike, x_goal: npt.ArrayLike | None = None, *,
                 P: npt.ArrayLike | None = None, R_u: npt.ArrayLike | None = None,
                 u_ref: npt.ArrayLike | None = None, limit_weight: float = 0.0):
        self.limit_weight = positive_float(limit_weight, "limit_weight", allow_zero=True)
        super().__init__(robot, Q, x_goal=x_goal, P=P, R_u=R_u, u_ref=u_ref,
                         wall=limit_wall(robot, self.limit_weight))
