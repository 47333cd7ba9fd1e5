"""NVC on an arm's tool task, with the target sampled over the horizon before each update: :class:`ArmTaskNVC`."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...control import NVC
from ...control.terminal_policy import TerminalPolicy
from .kinematics import solve_ik

#: a target that moved less than this [m, rad] keeps the posture reference
REFERENCE_MOVE = 1e-6


class ArmTaskNVC(NVC):
    """:class:`~nvc_pin.control.NVC` (eq. (8), Algorithm I, the feedback rollout and the terminal
    policy of :func:`~.problem.arm_task`) whose cost follows the task's target.

    Before each update at time ``t`` [s]: the frame's targets become the target at ``t + k dt``,
    ``k = 0..N``; when the target moves, the posture reference becomes the inverse kinematics of the
    last one (warm started from the previous reference, a few iterations), with its gravity torque
    as the control reference and the terminal policy's control.

    Args:
        task: the :class:`~.problem.ArmTask`; kwargs: ``task.controller_kwargs`` with overrides.
    """

    def __init__(self, task, kwargs: dict):
        kw = dict(kwargs)
        self.task = task
        policy = TerminalPolicy(task.problem, kw.pop("u_goal"), kw.pop("K_goal"))
        super().__init__(task.problem, kw.pop("settings", None), terminal_policy=policy, **kw)
        self.policy = policy
        self._q_ref = np.array(task.q_goal, dtype=float)
        self._ref_pose = task.target.pose_at(0.0)
        self._data = task.problem.robot.model.createData()

    def reference_posture(self) -> np.ndarray:
        """The posture reference (nq,) the cost regularises towards now."""
        return self._q_ref.copy()

    def follow(self, t: float) -> None:
        """The cost's targets at the horizon's nodes from ``t`` [s], and the posture reference (see the class)."""
        p, task = self.problem, self.task
        cost, N, dt = p.cost_model, p.N, p.dt
        cost.set_targets(task.target.poses(t, dt, N + 1), N + 1)
        if not task.target.moves:
            return
        end = task.target.pose_at(t + N * dt)
        d = pin.log6(self._ref_pose.actInv(end)).vector
        if np.abs(d).max() < REFERENCE_MOVE:
            return
        robot = p.robot
        sol = solve_ik(robot, task.frame, end, self._q_ref, rest=task.q_goal, iterations=8, data=self._data)
        self._q_ref, self._ref_pose = sol.q, end
        cost.x_goal = np.concatenate([sol.q, self._joint_velocity(sol.q, end, task.target.pose_at(t + (N + 1) * dt), dt)])
        g = pin.computeGeneralizedGravity(robot.model, self._data, sol.q)
        u_ref = np.clip(np.linalg.lstsq(robot.actuation, g, rcond=None)[0], self.u_min, self.u_max)
        cost.u_ref = u_ref
        self.policy.u_goal = u_ref

    def _joint_velocity(self, q: np.ndarray, a: pin.SE3, b: pin.SE3, dt: float) -> np.ndarray:
        """The joint velocity (nv,) [rad/s] at ``q`` that moves the frame from ``a`` to ``b`` in ``dt``
        (least squares on the frame's LOCAL Jacobian; zero for a target at rest)."""
        nu = pin.log6(a.actInv(b)).vector / dt
        if not np.any(nu):
            return np.zeros(self.problem.robot.nv)
        model = self.problem.robot.model
        fid = self.problem.cost_model.frame_term.frame_id
        J = pin.computeFrameJacobian(model, self._data, q, fid, pin.LOCAL)
        return np.linalg.lstsq(J, nu, rcond=None)[0]

    def __call__(self, t: float, x) -> np.ndarray:
        self.follow(float(t))
        return super().__call__(t, x)
