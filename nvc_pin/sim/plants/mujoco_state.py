"""Pinocchio's state ``x = (q, v)`` and MuJoCo's ``(qpos, qvel)`` of the same robot, joint by joint.

Joints are matched by name (Pinocchio's joint name = the URDF's = MuJoCo's). Conventions:

=============  ================================  ======================================
joint          Pinocchio ``q`` / ``v``           MuJoCo ``qpos`` / ``qvel``
=============  ================================  ======================================
revolute,      angle [rad] or offset [m]         the same
prismatic
continuous     ``(cos, sin)`` / rate              angle ``atan2(sin, cos)`` / rate
free-flyer     ``(p, qx, qy, qz, qw)`` /          ``(p, qw, qx, qy, qz)`` /
               ``(R^T pdot, omega_local)``        ``(pdot, omega_local)`` (world linear)
=============  ================================  ======================================

``p`` is the root link's origin in the world, ``R`` its orientation and ``omega_local`` its
angular velocity in its own frame. Generalized forces map like velocities (they are dual to
them); on a free-flyer's translation MuJoCo's force is ``R f`` and turns with the body.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...exceptions import ModelMismatch, URDFError
from ...model.robot import Robot

#: Pinocchio's revolute joints (one coordinate, the angle), MuJoCo's hinge.
REVOLUTE_JOINTS = frozenset({"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"})
#: Pinocchio's prismatic joints (one coordinate, the offset), MuJoCo's slide.
PRISMATIC_JOINTS = frozenset({"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"})
#: Pinocchio joint types with one coordinate, MuJoCo's hinge or slide.
SCALAR_JOINTS = REVOLUTE_JOINTS | PRISMATIC_JOINTS
#: Pinocchio's continuous joints, ``(cos, sin)`` in ``q``, MuJoCo's hinge.
CONTINUOUS_JOINTS = frozenset({"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
                               "JointModelRevoluteUnboundedUnaligned"})
FREE_FLYER = "JointModelFreeFlyer"


class StateMap:
    """Index maps between the two states of one robot, built once.

    Args:
        mujoco: the ``mujoco`` module.
        mj_model: MuJoCo's compiled model of the robot's URDF.
        robot: the robot.
        source: the URDF's path (for error messages).

    Attributes:
        v_pin, v_mj: every degree of freedom's index in ``v`` and in ``qvel`` (nv,), so that
            ``qvel[v_mj] = v[v_pin]`` up to the free-flyers' rotation.
        free: ``(idx_q, qposadr, idx_v, dofadr)`` of each free-flyer.

    Raises:
        URDFError: a joint of the robot that MuJoCo's model lacks, or another number of degrees of freedom.
        ModelMismatch: a joint of another type (a prismatic joint that MuJoCo's model has as a hinge).
    """

    def __init__(self, mujoco, mj_model, robot: Robot, source: str):
        mj, m, model = mujoco, mj_model, robot.model
        self.nq, self.nx, self.mj_nq, self.mj_nv = robot.nq, robot.nx, m.nq, m.nv
        names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
        hinge, slide, free = (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE),
                              int(mj.mjtJoint.mjJNT_FREE))
        q_pin: list[int] = []
        q_mj: list[int] = []
        c_pin: list[int] = []
        c_mj: list[int] = []
        v_pin: list[int] = []
        v_mj: list[int] = []
        self.free: list[tuple[int, int, int, int]] = []
        for jname, joint in zip(robot.joint_names, list(model.joints)[1:]):
            if jname not in names:
                raise URDFError(source, f"MuJoCo's model has no joint {jname!r} of the robot; "
                                        f"its joints: {', '.join(map(str, names))}")
            i = names.index(jname)
            kind, qa, va = int(m.jnt_type[i]), int(m.jnt_qposadr[i]), int(m.jnt_dofadr[i])
            short = joint.shortname()
            if (short in REVOLUTE_JOINTS and kind == hinge) or (short in PRISMATIC_JOINTS and kind == slide):
                q_pin.append(joint.idx_q)
                q_mj.append(qa)
            elif short in CONTINUOUS_JOINTS and kind == hinge:
                c_pin.append(joint.idx_q)
                c_mj.append(qa)
            elif short == FREE_FLYER and kind == free:
                self.free.append((joint.idx_q, qa, joint.idx_v, va))
            else:
                raise ModelMismatch(source, jname, "the joint type", mj.mjtJoint(kind).name, short,
                                    "the same kind of joint: revolute or continuous - hinge, prismatic - slide, "
                                    "free-flyer - free")
            v_pin.extend(range(joint.idx_v, joint.idx_v + joint.nv))
            v_mj.extend(range(va, va + joint.nv))
        if m.nv != model.nv:
            raise URDFError(source, f"MuJoCo's model has {m.nv} degrees of freedom, the robot {model.nv}")
        self._q_pin, self._q_mj = np.array(q_pin, dtype=np.intp), np.array(q_mj, dtype=np.intp)
        self._c_pin, self._c_mj = np.array(c_pin, dtype=np.intp), np.array(c_mj, dtype=np.intp)
        self.v_pin, self.v_mj = np.array(v_pin, dtype=np.intp), np.array(v_mj, dtype=np.intp)

    def to_mujoco(self, x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of Pinocchio's state ``x`` (nq+nv,)."""
        x = np.asarray(x, dtype=float)
        q, v = x[: self.nq], x[self.nq :]
        qpos, qvel = np.empty(self.mj_nq), np.empty(self.mj_nv)
        qpos[self._q_mj] = q[self._q_pin]
        qpos[self._c_mj] = np.arctan2(q[self._c_pin + 1], q[self._c_pin])
        qvel[self.v_mj] = v[self.v_pin]
        for qp, qm, vp, vm in self.free:
            qpos[qm : qm + 3] = q[qp : qp + 3]
            qpos[qm + 3] = q[qp + 6]
            qpos[qm + 4 : qm + 7] = q[qp + 3 : qp + 6]
            rot = pin.Quaternion(q[qp + 6], q[qp + 3], q[qp + 4], q[qp + 5]).normalized().matrix()
            qvel[vm : vm + 3] = rot @ v[vp : vp + 3]
        return qpos, qvel

    def from_mujoco(self, qpos: npt.ArrayLike, qvel: npt.ArrayLike) -> np.ndarray:
        """Pinocchio's state ``x`` (nq+nv,) of MuJoCo's ``qpos``, ``qvel`` (quaternions normalized)."""
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        x = np.empty(self.nx)
        q, v = x[: self.nq], x[self.nq :]
        q[self._q_pin] = qpos[self._q_mj]
        angle = qpos[self._c_mj]
        q[self._c_pin] = np.cos(angle)
        q[self._c_pin + 1] = np.sin(angle)
        v[self.v_pin] = qvel[self.v_mj]
        for qp, qm, vp, vm in self.free:
            quat = qpos[qm + 3 : qm + 7] / np.linalg.norm(qpos[qm + 3 : qm + 7])
            q[qp : qp + 3] = qpos[qm : qm + 3]
            q[qp + 3 : qp + 6] = quat[1:]
            q[qp + 6] = quat[0]
            rot = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).matrix()
            v[vp : vp + 3] = rot.T @ qvel[vm : vm + 3]
        return x
