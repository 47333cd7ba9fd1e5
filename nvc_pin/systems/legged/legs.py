"""Leg inverse kinematics: the joint angles that put a foot at a point, the rest of the robot held.

A quadruped's leg is the chain of joints between the base and a foot frame (three revolute joints
on every robot of :data:`~nvc_pin.systems.legged.robots.QUADRUPED_FEET`). :class:`LegIK` solves
``p_foot(q) = p*`` for that leg's joints by damped Gauss-Newton on the frame's world-aligned
Jacobian (all legs at once, warm-started), the joint reference of a stance on feet that moved and of
a gait.

The legs' kinematics are read once from the model (each joint's placement in its parent, its axis,
the foot frame's placement in its joint) and evaluated in numpy for a batch of configurations at
once (:meth:`LegIK.solve_batch`: every knot of a horizon in one pass per iteration). For a revolute
joint ``j`` with world axis ``w_j`` through ``o_j`` the foot's world-aligned Jacobian column is
``w_j x (p - o_j)``, Pinocchio's ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)[:3]`` (the tests hold the
two against each other).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter

#: Gauss-Newton iterations and damping [m^2] of the leg IK
IK_ITERATIONS = 8
IK_DAMPING = 1e-6


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (3,) (numpy's ``cross`` without its axis handling)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class LegIK:
    """Per-foot leg IK on ``model`` (see the module).

    Args:
        model: the Pinocchio model (free-flyer base); foot_ids: the feet's frame indices.

    Attributes:
        legs: per foot, the tangent indices (into ``v``) of its leg's joints, and the ``q`` indices.
        cols, tangent: the same as arrays (nfeet, n), ``cols`` into the joint vector ``q[nq_root:]``.
        root, nq_root, root_placement: the joint the legs hang from (the free flyer), its
            configuration size, its placement in the universe.

    Raises:
        InvalidParameter: a leg that is not a chain of revolute joints hung from the base, or legs
            with different numbers of joints.
    """

    def __init__(self, model: pin.Model, foot_ids):
        self.model = model
        self.foot_ids = tuple(foot_ids)
        self.legs: list[tuple[np.ndarray, np.ndarray]] = []
        data = model.createData()
        chains = []
        for fid in self.foot_ids:
            joint = model.frames[fid].parentJoint
            chain = [j for j in model.supports[joint] if j > 0 and model.joints[j].nv == 1]
            self.legs.append((np.array([model.joints[j].idx_v for j in chain]),
                              np.array([model.joints[j].idx_q for j in chain])))
            chains.append(chain)
        self.root = model.parents[chains[0][0]] if chains and chains[0] else 0
        #: configuration entries of the base (the root joint's), before the joints
        self.nq_root = model.joints[self.root].nq if self.root > 0 else 0
        n = {len(c) for c in chains}
        if len(n) != 1:
            raise InvalidParameter("legs", [len(c) for c in chains], "legs of the same number of joints")
        for fid, chain in zip(self.foot_ids, chains):
            parents = [self.root] + chain[:-1]
            if any(model.parents[j] != p for j, p in zip(chain, parents)) or chain[-1] != model.frames[fid].parentJoint:
                raise InvalidParameter("legs", model.frames[fid].name, "a chain of 1-dof joints hung from the base")
            for j in chain:
                S = np.asarray(data.joints[j].S).reshape(6)
                if model.joints[j].nq != 1 or np.any(S[:3] != 0.0):
                    raise InvalidParameter("legs", model.names[j], "revolute joints (nq = nv = 1)")
        # the chain's constants: joint placements in their parents, unit axes, the foot in its joint
        self._P = np.array([[model.jointPlacements[j].translation for j in c] for c in chains])  # (L, n, 3)
        self._Rp = np.array([[model.jointPlacements[j].rotation for j in c] for c in chains])  # (L, n, 3, 3)
        axes = np.array([[np.asarray(data.joints[j].S).reshape(6)[3:] for j in c] for c in chains])
        self._A = axes / np.linalg.norm(axes, axis=2, keepdims=True)
        self._K = np.array([[_skew(a) for a in la] for la in self._A])  # (L, n, 3, 3)
        self._K2 = self._K @ self._K
        self._eye = np.eye(3)
        self._C0, self._C1, self._C2 = self._Rp, self._Rp @ self._K, self._Rp @ self._K2
        self._w = (self._Rp @ self._A[..., None])[..., 0]  # the joints' axes in their parents
        self._pf = np.array([model.frames[fid].placement.translation for fid in self.foot_ids])  # (L, 3)
        #: the root joint's placement in the universe (the base frame at the root's neutral)
        self.root_placement = model.jointPlacements[self.root] if self.root > 0 else pin.SE3.Identity()
        self._root = self.root_placement
        self._root_identity = bool(self._root.isIdentity())
        #: per leg, the joints' indices into the joint vector ``q[nq_root:]`` (L, n) and into ``v`` (L, n)
        self.cols = np.array([iq - self.nq_root for _, iq in self.legs])
        self.tangent = np.array([iv for iv, _ in self.legs])

    def base_placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The root joint's world placements ``(R (K, 3, 3), p (K, 3))`` of configurations (K, nq):
        its placement in the universe times the free flyer's ``(x, y, z, qx, qy, qz, qw)`` (Eigen's
        quaternion-to-matrix formula, as Pinocchio's kinematics)."""
        x, y, z, w = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
        tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
        twx, twy, twz = tx * w, ty * w, tz * w
        txx, txy, txz = tx * x, ty * x, tz * x
        tyy, tyz, tzz = ty * y, tz * y, tz * z
        R = np.empty((q.shape[0], 3, 3))
        R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
        R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
        R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
        if self._root_identity:
            return R, q[:, :3]
        root = self._root
        return root.rotation @ R, q[:, :3] @ root.rotation.T + root.translation

    def kinematics(self, joints: np.ndarray, base: tuple[np.ndarray, np.ndarray] | None = None,
                   jacobians: bool = True):
        """Feet and their Jacobians for a batch of joint vectors ``joints`` (B, nq - nq_root).

        Args:
            base: the root joint's world placement per row ``(R (B, 3, 3), p (B, 3))``; default the
                root at its neutral (the base frame).

        Returns:
            ``(p, J)``: the feet (B, L, 3) [m] and their world-aligned Jacobians on each leg's joints
            (B, L, 3, n) [m/rad] (``None`` without ``jacobians``).
        """
        B = joints.shape[0]
        qa = joints[:, self.cols]  # (B, L, n)
        L, n = self.cols.shape
        s, c = np.sin(qa)[..., None, None], 1.0 - np.cos(qa)[..., None, None]
        origins = np.empty((B, L, n, 3))
        axes = np.empty((B, L, n, 3))
        # in the root joint's frame: joint j turns by Rp_j Rot(a_j, q_j) = C0_j + sin C1_j + (1 - cos) C2_j
        origins[:, :, 0] = self._P[:, 0]
        axes[:, :, 0] = self._w[:, 0]
        R = self._C0[:, 0] + s[:, :, 0] * self._C1[:, 0] + c[:, :, 0] * self._C2[:, 0]
        p = origins[:, :, 0]
        for j in range(1, n):
            p = p + (R @ self._P[:, j, :, None])[..., 0]
            origins[:, :, j] = p
            axes[:, :, j] = (R @ self._w[:, j, :, None])[..., 0]
            R = R @ (self._C0[:, j] + s[:, :, j] * self._C1[:, j] + c[:, :, j] * self._C2[:, j])
        foot = p + (R @ self._pf[:, :, None])[..., 0]
        J = np.swapaxes(cross(axes, foot[:, :, None, :] - origins), -1, -2) if jacobians else None
        if base is None and self._root_identity:
            return foot, J
        if base is None:
            Rb, pb = self._root.rotation[None, None], self._root.translation
        else:
            Rb, pb = base[0][:, None], base[1][:, None, :]
        return pb + (Rb @ foot[..., None])[..., 0], None if J is None else Rb @ J

    def solve_batch(self, joints: np.ndarray, targets: np.ndarray, tol: float = 1e-6,
                    base: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Joint vectors (B, nq - nq_root) with every leg of row ``b`` moved so that foot ``i`` is at
        ``targets[b, i]`` (B, nfeet, 3) [m] (in the base frame, or the world for ``base``, see
        :meth:`kinematics`), from ``joints``' angles (warm starts). Each row iterates until all its
        feet are within ``tol`` [m] (at most :data:`IK_ITERATIONS` damped Gauss-Newton steps), as the
        rows were solved one by one."""
        Q = np.array(joints, dtype=float)
        rows = np.arange(Q.shape[0])
        eye = IK_DAMPING * self._eye
        for _ in range(IK_ITERATIONS):
            sub = None if base is None else (base[0][rows], base[1][rows])
            foot, J = self.kinematics(Q[rows], sub)
            res = targets[rows] - foot
            far = np.max(np.einsum("bij,bij->bi", res, res), axis=1) >= tol * tol
            if not far.any():
                break
            rows, res, J = rows[far], res[far], J[far]
            Jt = np.swapaxes(J, -1, -2)
            step = (Jt @ np.linalg.solve(J @ Jt + eye, res[..., None]))[..., 0]
            Q[rows[:, None, None], self.cols] += step
        return Q

    def solve_all(self, q: np.ndarray, targets: np.ndarray, tol: float = 1e-6) -> np.ndarray:
        """``q`` with every leg moved so that foot ``i`` is at ``targets[i]`` (nfeet, 3) [m, world],
        all legs at once, from ``q``'s angles (a warm start; the base where ``q`` puts it)."""
        q = np.array(q, dtype=float)
        r = self.nq_root
        base = self.base_placements(q[None]) if r == 7 else (self._root.rotation[None], self._root.translation[None])
        q[r:] = self.solve_batch(q[None, r:], np.asarray(targets, dtype=float)[None], tol, base)[0]
        return q
