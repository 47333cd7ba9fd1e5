"""Joint postures of a reach: parsing, position limits, the start, and the goals of a benchmark.

Position limits are those of the model (the URDF's ``<limit lower upper>``) on revolute and
prismatic joints; continuous joints have none. Goals are kept a margin inside the limits
(:attr:`BoundedJoint.margin`). Prismatic joints count :data:`PRISMATIC_SCALE` metres as one radian
wherever a reach mixes units (offsets of the goals, tolerances, cost weights).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...model.robot import Robot

#: Metres of a prismatic joint that count as one radian (goal offsets, tolerances, weights).
PRISMATIC_SCALE = 0.1
#: Margin kept inside the position limits by the start and the goal makers [rad]
#: (prismatic: times :data:`PRISMATIC_SCALE`), at most :data:`MARGIN_SHARE` of the range.
LIMIT_MARGIN = 0.05
MARGIN_SHARE = 0.1


class JointLimitError(InvalidParameter):
    """A posture outside a joint's position limits.

    Attributes:
        joint: the joint's name; value: the position given [rad or m];
        lower, upper: the joint's limits [rad or m].
    """

    def __init__(self, what: str, joint: str, value: float, lower: float, upper: float):
        self.joint, self.lower, self.upper = joint, float(lower), float(upper)
        super().__init__(f"{what}[{joint!r}]", float(value),
                         f"a position within the joint's limits [{lower:.6g}, {upper:.6g}]")


class BoundedJoint(NamedTuple):
    """A joint with one coordinate and finite position limits [rad or m]."""

    name: str
    idx_q: int
    idx_v: int
    lower: float
    upper: float
    prismatic: bool

    @property
    def margin(self) -> float:
        """The margin kept inside the limits [rad or m] (see :data:`LIMIT_MARGIN`)."""
        unit = PRISMATIC_SCALE if self.prismatic else 1.0
        return min(LIMIT_MARGIN * unit, MARGIN_SHARE * (self.upper - self.lower))


def _is_prismatic(joint) -> bool:
    return joint.shortname().startswith("JointModelP")


def bounded_joints(robot: Robot) -> list[BoundedJoint]:
    """The revolute and prismatic joints of ``robot`` with finite limits, in model order."""
    m = robot.model
    out = []
    for name, j in zip(robot.joint_names, list(m.joints)[1:]):
        if j.nq != 1 or j.nv != 1:
            continue
        lo, hi = float(m.lowerPositionLimit[j.idx_q]), float(m.upperPositionLimit[j.idx_q])
        if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
            out.append(BoundedJoint(name, j.idx_q, j.idx_v, lo, hi, _is_prismatic(j)))
    return out


def joint_scales(robot: Robot) -> np.ndarray:
    """Per degree of freedom (nv,): 1 [rad] for a rotation, :data:`PRISMATIC_SCALE` [m] for a translation."""
    s = np.ones(robot.nv)
    for j in list(robot.model.joints)[1:]:
        if _is_prismatic(j):
            s[j.idx_v : j.idx_v + j.nv] = PRISMATIC_SCALE
    return s


def configuration(robot: Robot, positions, what: str = "goal_q") -> np.ndarray:
    """A configuration ``q`` (nq,) from joint positions [rad or m].

    Args:
        robot: the robot.
        positions: ``{joint name: position}`` (other joints neutral), one position per degree
            of freedom (``nv`` numbers, flat robots; a continuous joint by its angle), or ``nq``
            raw configuration entries.
        what: the argument's name in error messages.

    Raises:
        JointNotFound: an unknown joint name (the message lists the valid ones).
        InvalidParameter: a count that is neither ``nv`` nor ``nq``, or a configuration off the
            manifold (``cos^2 + sin^2 != 1``).
    """
    if isinstance(positions, Mapping):
        return robot.state(positions)[: robot.nq]
    try:
        values = np.asarray(positions, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InvalidParameter(what, positions, f"{robot.nv} joint positions or {robot.nq} configuration entries") from None
    if values.size == robot.nq:
        q = values.copy()
    elif values.size == robot.nv and robot.is_flat:
        q = pin.neutral(robot.model)
        for j in list(robot.model.joints)[1:]:
            val = values[j.idx_v : j.idx_v + j.nv]
            if j.nq == 2 and j.nv == 1:
                q[j.idx_q : j.idx_q + 2] = np.cos(val[0]), np.sin(val[0])
            else:
                q[j.idx_q : j.idx_q + j.nq] = val
    else:
        raise InvalidParameter(what, values.tolist(), f"{robot.nv} joint positions or {robot.nq} configuration entries")
    return robot.validate_state(np.concatenate([q, np.zeros(robot.nv)]), what)[: robot.nq]


def check_within_limits(robot: Robot, q: npt.ArrayLike, what: str = "goal_q") -> None:
    """Raise :class:`JointLimitError` naming the first joint of ``q`` (nq,) outside its limits."""
    q = np.asarray(q, dtype=float)
    for b in bounded_joints(robot):
        tol = 1e-9 * max(1.0, abs(b.lower), abs(b.upper))
        if not b.lower - tol <= q[b.idx_q] <= b.upper + tol:
            raise JointLimitError(what, b.name, q[b.idx_q], b.lower, b.upper)


def clip_inside(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """``q`` (nq,) with every bounded joint clipped to its limits shrunk by its margin."""
    q = np.array(q, dtype=float)
    for b in bounded_joints(robot):
        q[b.idx_q] = min(max(q[b.idx_q], b.lower + b.margin), b.upper - b.margin)
    return q


def start_posture(robot: Robot) -> np.ndarray:
    """The neutral configuration (nq,), moved a margin inside the limits on the joints where it
    lies outside or on them (e.g. the Panda's elbow, whose range excludes 0)."""
    return clip_inside(robot, pin.neutral(robot.model))


def offset_goal(robot: Robot, q0: npt.ArrayLike, offset: float = 0.4) -> np.ndarray:
    """The goal (nq,) ``offset`` [rad] from ``q0`` on every joint (prismatic: ``offset``
    :data:`PRISMATIC_SCALE` m): ``+offset`` where that stays a margin inside the limits, else
    ``-offset``, else as far as the margins allow towards the roomier side."""
    q0 = np.asarray(q0, dtype=float)
    step = offset * joint_scales(robot)
    for b in bounded_joints(robot):
        lo, hi, x, d = b.lower + b.margin, b.upper - b.margin, q0[b.idx_q], step[b.idx_v]
        if x + d > hi:
            d = -d if x - d >= lo else (hi - x if hi - x >= x - lo else lo - x)
        step[b.idx_v] = d
    return pin.integrate(robot.model, q0, step)


def random_goals(robot: Robot, q0: npt.ArrayLike, count: int, seed: int = 0, low: float = 0.4,
                 high: float = 0.8) -> np.ndarray:
    """``count`` random goals (count, nq) around ``q0``.

    Each joint moves by ``s d`` with ``d ~ U(low, high)`` [rad] (prismatic: times
    :data:`PRISMATIC_SCALE` m) and a fair random sign ``s``, independently; the result is
    clipped a margin inside the limits (:func:`clip_inside`), so a joint near a limit may move
    less. Continuous joints are not clipped. ``numpy.random.default_rng(seed)`` draws them.
    """
    if not (0 <= low <= high):
        raise InvalidParameter("low, high", (low, high), "0 <= low <= high [rad]")
    rng = np.random.default_rng(seed)
    q0 = np.asarray(q0, dtype=float)
    scale = joint_scales(robot)
    goals = np.empty((count, robot.nq))
    for i in range(count):
        d = rng.uniform(low, high, robot.nv) * rng.choice([-1.0, 1.0], robot.nv) * scale
        goals[i] = clip_inside(robot, pin.integrate(robot.model, q0, d))
    return goals


def limit_violation(robot: Robot, X: np.ndarray) -> tuple[float, str | None]:
    """``(largest excursion beyond a position limit [rad or m], its joint)`` over the states ``X``
    (K, nq+nv); ``(0.0, None)`` when every state is inside."""
    worst, joint = 0.0, None
    for b in bounded_joints(robot):
        qj = X[:, b.idx_q]
        v = float(max(0.0, (b.lower - qj).max(), (qj - b.upper).max()))
        if v > worst:
            worst, joint = v, b.name
    return worst, joint
