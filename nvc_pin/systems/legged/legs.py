"""Leg inverse kinematics: the joint angles that put a foot at a point, the rest of the robot held.

A quadruped's leg is the chain of joints between the base and a foot frame (three revolute joints
on every robot of :data:`~nvc_pin.systems.legged.robots.QUADRUPED_FEET`). :class:`LegIK` solves
``p_foot(q) = p*`` for that leg's joints by damped Gauss-Newton on the frame's world-aligned
Jacobian (all legs at once, warm-started), the joint reference of a stance on feet that moved and of
a gait.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: Gauss-Newton iterations and damping [m^2] of the leg IK
IK_ITERATIONS = 8
IK_DAMPING = 1e-6


class LegIK:
    """Per-foot leg IK on ``model`` (see the module).

    Args:
        model: the Pinocchio model (free-flyer base); foot_ids: the feet's frame indices.

    Attributes:
        legs: per foot, the tangent indices (into ``v``) of its leg's joints, and the ``q`` indices.
    """

    def __init__(self, model: pin.Model, foot_ids):
        self.model, self.data = model, model.createData()
        self.foot_ids = tuple(foot_ids)
        self.legs: list[tuple[np.ndarray, np.ndarray]] = []
        for fid in self.foot_ids:
            joint = model.frames[fid].parentJoint
            chain = [j for j in model.supports[joint] if j > 0 and model.joints[j].nv == 1]
            self.legs.append((np.array([model.joints[j].idx_v for j in chain]),
                              np.array([model.joints[j].idx_q for j in chain])))

    def solve_all(self, q: np.ndarray, targets: np.ndarray, tol: float = 1e-6) -> np.ndarray:
        """``q`` with every leg moved so that foot ``i`` is at ``targets[i]`` (nfeet, 3) [m, world],
        all legs at once (one kinematics pass and one batched 3x3 solve per iteration), from ``q``'s
        angles (a warm start)."""
        model, data = self.model, self.data
        q = q.copy()
        nf = len(self.foot_ids)
        J = np.empty((nf, 3, 3))
        for _ in range(IK_ITERATIONS):
            pin.framesForwardKinematics(model, data, q)
            res = targets - np.array([data.oMf[fid].translation for fid in self.foot_ids])
            if float(np.max(np.einsum("ij,ij->i", res, res))) < tol * tol:
                break
            pin.computeJointJacobians(model, data, q)
            for i, fid in enumerate(self.foot_ids):
                J[i] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, self.legs[i][0]]
            JJ = np.matmul(J, J.transpose(0, 2, 1)) + IK_DAMPING * np.eye(3)
            step = np.matmul(J.transpose(0, 2, 1), np.linalg.solve(JJ, res[:, :, None]))[:, :, 0]
            for i in range(nf):
                q[self.legs[i][1]] += step[i]
        return q
