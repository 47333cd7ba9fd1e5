"""An arm's tool frame and its inverse kinematics: :func:`tool_frame`, :func:`solve_ik`, :func:`pose_error`.

* The default tool is the last frame on the deepest joint of the chain that is not a finger's or a
  gripper's (a joint whose name holds ``finger`` or ``gripper``): ``panda_hand_tcp`` on the Panda,
  ``tool0`` on the UR5.
* The inverse kinematics is damped least squares on ``log6(T^-1 M(q))`` (the cost's own error), the
  step projected inside the position limits, with a null-space pull towards a rest posture on a
  redundant arm. It is the posture reference of the task (:mod:`.problem`), not the controller.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...model.robot import Robot
from ...ocp.frame_cost import frame_id

#: words in a joint's name that make it a hand's, not the arm's
HAND_WORDS = ("finger", "gripper")


def _is_hand(name: str) -> bool:
    low = name.lower()
    return any(w in low for w in HAND_WORDS)


def tool_frame(robot: Robot) -> str:
    """The default tool frame's name (see the module).

    Raises:
        InvalidParameter: a model without a moving joint outside the hand.
    """
    model = robot.model
    depth = {0: 0}
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + 1
    arm = [j for j in range(1, model.njoints) if not _is_hand(model.names[j])]
    if not arm:
        raise InvalidParameter("robot", robot.name, "a robot with a joint that is not a finger's or a gripper's")
    deepest = max(arm, key=lambda j: (depth[j], j))
    frames = [i for i, f in enumerate(model.frames) if f.parentJoint == deepest]
    return model.frames[frames[-1]].name


#: random candidates of :func:`ready_posture` without an SRDF posture
READY_CANDIDATES = 64


def _srdf_postures(robot: Robot) -> list[np.ndarray]:
    """The SRDF's reference configurations next to the URDF (``../srdf/<name>.srdf``), if any."""
    import glob
    import os

    path = getattr(robot, "urdf_path", None)
    if not path:
        return []
    folder = os.path.dirname(os.path.dirname(path))
    stem = os.path.splitext(os.path.basename(path))[0]
    out = []
    for srdf in sorted(glob.glob(os.path.join(folder, "srdf", "*.srdf"))):
        if os.path.splitext(os.path.basename(srdf))[0] not in (stem, stem.split("_")[0]):
            continue
        model = robot.model.copy()
        try:
            pin.loadReferenceConfigurations(model, srdf, False)
        except Exception:  # a malformed SRDF: none from it
            continue
        out.extend(np.array(kv.data(), dtype=float) for kv in model.referenceConfigurations)
    return [q for q in out if q.shape == (robot.nq,)]


def manipulability(robot: Robot, frame: str | int, q: np.ndarray, data: pin.Data | None = None) -> float:
    """The smallest singular value of the frame's LOCAL Jacobian at ``q`` (0 at a singularity) [m or 1]."""
    data = robot.model.createData() if data is None else data
    J = pin.computeFrameJacobian(robot.model, data, q, frame_id(robot, frame), pin.LOCAL)
    return float(np.linalg.svd(J, compute_uv=False)[min(J.shape) - 1])


def idle_joints(robot: Robot, frame: str | int, q: np.ndarray) -> list[tuple[int, int]]:
    """``(idx_q, idx_v)`` of the one-dof joints that do not move ``frame`` at ``q`` (a hand's fingers):
    their column of the frame's Jacobian is zero."""
    J = pin.computeFrameJacobian(robot.model, robot.model.createData(), q, frame_id(robot, frame), pin.LOCAL)
    return [(j.idx_q, j.idx_v) for j in list(robot.model.joints)[1:]
            if j.nq == 1 and j.nv == 1 and np.linalg.norm(J[:, j.idx_v]) <= 1e-9]


def _centre_idle(robot: Robot, frame: str | int, q: np.ndarray) -> np.ndarray:
    """``q`` with the :func:`idle_joints` in the middle of their ranges."""
    q = np.array(q, dtype=float)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for iq, _ in idle_joints(robot, frame, q):
        if np.isfinite(lo[iq]) and np.isfinite(hi[iq]):
            q[iq] = 0.5 * (lo[iq] + hi[iq])
    return q


def ready_posture(robot: Robot, frame: str | int) -> np.ndarray:
    """The start of a tool task (nq,): the SRDF's first reference posture inside the limits (the
    Panda's ``default``), else the posture of largest :func:`manipulability` among the reach's start
    (:func:`~nvc_pin.systems.reach.start_posture`) and :data:`READY_CANDIDATES` random postures in the
    middle half of every joint's range (seed 0): neutral postures are often singular (the UR5's
    stretched arm). The joints that do not move the tool (fingers) sit mid-range."""
    from ..reach.postures import clip_inside, start_posture

    for q in _srdf_postures(robot):
        q = _centre_idle(robot, frame, q)
        if np.allclose(clip_inside(robot, q), q):
            return q
    model, data = robot.model, robot.model.createData()
    best = start_posture(robot)
    score = manipulability(robot, frame, best, data)
    rng = np.random.default_rng(0)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    ok = np.isfinite(lo) & np.isfinite(hi)
    mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
    for _ in range(READY_CANDIDATES):
        q = best.copy()
        q[ok] = rng.uniform(mid[ok] - half[ok], mid[ok] + half[ok])
        q = clip_inside(robot, q)
        m = manipulability(robot, frame, q, data)
        if m > score:
            best, score = q, m
    return _centre_idle(robot, frame, best)


class IKSolution(NamedTuple):
    """``q`` (nq,), the remaining error ``|log6|`` split in ``position`` [m] and ``angle`` [rad], and
    whether it ``converged`` below the tolerances."""

    q: np.ndarray
    position: float
    angle: float
    converged: bool


def pose_error(M: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    """``(position [m], angle [rad])`` of ``M`` from ``target``: the distance of the origins and the
    rotation angle of ``R_target^T R``."""
    angle = float(np.linalg.norm(pin.log3(target.rotation.T @ M.rotation)))
    return float(np.linalg.norm(M.translation - target.translation)), angle


def solve_ik(robot: Robot, frame: str | int, target: pin.SE3, q0: np.ndarray, *, rest: np.ndarray | None = None,
             iterations: int = 200, position_tol: float = 1e-6, angle_tol: float = 1e-6, damping: float = 1e-8,
             margin: float = 0.02, data: pin.Data | None = None) -> IKSolution:
    """``q`` with the frame at ``target``, from ``q0`` (see the module).

    Args:
        robot: a flat robot; frame: the frame's name or index; target: the pose.
        q0: the first guess (nq,); rest: the null-space posture (default ``q0``).
        iterations: at most this many steps; position_tol [m], angle_tol [rad]: convergence.
        damping: the least squares' damping ``lambda`` (squared) [1].
        margin: the steps stay this far inside the position limits [rad or m].
        data: a Pinocchio ``Data`` to reuse.
    """
    model = robot.model
    data = model.createData() if data is None else data
    fid = frame_id(robot, frame)
    lo = model.lowerPositionLimit + margin
    hi = model.upperPositionLimit - margin
    bounded = np.isfinite(model.lowerPositionLimit) & np.isfinite(model.upperPositionLimit) & (lo < hi)
    q = np.array(q0, dtype=float)
    rest = q.copy() if rest is None else np.asarray(rest, dtype=float)
    pos = ang = np.inf
    for _ in range(iterations):
        pin.computeJointJacobians(model, data, q)
        M = pin.updateFramePlacement(model, data, fid)
        E = target.actInv(M)
        e = pin.log6(E).vector
        pos, ang = pose_error(M, target)
        if pos < position_tol and ang < angle_tol:
            return IKSolution(q, pos, ang, True)
        J = pin.Jlog6(E) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        JJt = J @ J.T + damping * np.eye(6)
        dq = -J.T @ np.linalg.solve(JJt, e)
        null = np.eye(model.nv) - J.T @ np.linalg.solve(JJt, J)
        dq += 0.1 * null @ pin.difference(model, q, rest)
        q = pin.integrate(model, q, dq)
        q[bounded] = np.clip(q[bounded], lo[bounded], hi[bounded])
    return IKSolution(q, pos, ang, bool(pos < position_tol and ang < angle_tol))
