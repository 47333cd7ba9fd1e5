"""Whether a closed-loop run reached its goal: :func:`reach_outcome`.

"Reached" means: the run did not diverge, and from ``time_to_goal`` to the end every joint is
within ``tol`` of the goal [rad] and moves slower than ``velocity_tol`` [rad/s] (prismatic joints:
both times :data:`~.postures.PRISMATIC_SCALE`, i.e. 2 mm and 10 mm/s by default).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ...sim.closed_loop import SimulationResult
from .postures import joint_scales, limit_violation

#: Default tolerances: position [rad], velocity [rad/s].
POSITION_TOL, VELOCITY_TOL = 0.02, 0.1


@dataclass(frozen=True)
class ReachOutcome:
    """What a reach achieved.

    Attributes:
        reached: within the tolerances from ``time_to_goal`` to the end, without divergence.
        time_to_goal: the first time [s] after which the run stays within them (``None``: never).
        final_position_error: largest joint error at the end [rad; prismatic / PRISMATIC_SCALE].
        final_velocity: largest joint speed at the end [rad/s; prismatic / PRISMATIC_SCALE].
        max_position_error: largest joint error after ``time_to_goal`` (the whole run if never reached).
        max_limit_violation: largest excursion beyond a position limit over the run [rad or m].
        limit_violation_joint: its joint (``None`` when the run stayed inside).
        status: the run's status (``"completed"`` or ``"diverged: ..."``).
    """

    reached: bool
    time_to_goal: float | None
    final_position_error: float
    final_velocity: float
    max_position_error: float
    max_limit_violation: float
    limit_violation_joint: str | None
    status: str

    def as_dict(self) -> dict:
        """JSON-ready fields."""
        return asdict(self)


def reach_outcome(result: SimulationResult, x_goal: np.ndarray, tol: float = POSITION_TOL,
                  velocity_tol: float = VELOCITY_TOL) -> ReachOutcome:
    """The :class:`ReachOutcome` of ``result`` for the goal state ``x_goal`` (nq+nv,) (see the module)."""
    robot = result.robot
    nv = robot.nv
    from ...model.manifold import StateManifold

    scale = joint_scales(robot)
    X = result.states
    finite = np.all(np.isfinite(X), axis=1)
    E = np.full((X.shape[0], 2 * nv), np.inf)
    if finite.any():
        E[finite] = StateManifold(robot).difference_batch(np.asarray(x_goal, dtype=float), X[finite])
    pos = np.abs(E[:, :nv] / scale).max(axis=1)
    vel = np.abs(E[:, nv:] / scale).max(axis=1)
    ok = (pos < tol) & (vel < velocity_tol)
    time_to_goal, first = None, 0
    if ok[-1] and not result.diverged:
        bad = np.flatnonzero(~ok)
        first = 0 if bad.size == 0 else int(bad[-1]) + 1
        time_to_goal = float(result.times[first] - result.times[0])
    worst, joint = limit_violation(robot, X[finite]) if finite.any() else (float("inf"), None)
    return ReachOutcome(reached=time_to_goal is not None, time_to_goal=time_to_goal,
                        final_position_error=float(pos[-1]), final_velocity=float(vel[-1]),
                        max_position_error=float(pos[first:].max()), max_limit_violation=worst,
                        limit_violation_joint=joint, status=result.status_text)
