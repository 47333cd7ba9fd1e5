"""``dJ/dU`` through a frame's pose on SE(3) (:class:`~nvc_pin.ocp.frame_cost.FramePoseCost`), flat robots.

Per random state: the robot's tool frame (:func:`~nvc_pin.systems.arm.kinematics.tool_frame`) against
one random target per step (positions within 0.3 m of the frame's start, rotations up to 1 rad
about a random axis), the frame weights in U(0.5, 2) over the frame's squared lever [1/m^2] and in
U(0.5, 2) [1/rad^2], running and terminal, with :func:`~.samples.random_cost`'s posture and control
terms: the gradient of the open rollout's ``J`` on each Euler path (:func:`~.gradients.problem_rows`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..dynamics.discretization_base import Discretization
from ..model.robot import Robot
from ..ocp.frame_cost import FramePoseCost, frame_id
from .gradients import problem_draws, problem_rows
from .report import DerivativeRow
from .samples import generator


def frame_draws(robot: Robot, seed: int, states: int, N: int) -> list[tuple[FramePoseCost, np.ndarray, np.ndarray]]:
    """The frame costs, starts and plans of :func:`frame_rows` (the starts and plans of
    :func:`~.gradients.problem_draws`, its posture and control weights)."""
    from ..systems.arm.kinematics import tool_frame

    frame = tool_frame(robot)
    fid, data = frame_id(robot, frame), robot.model.createData()
    out = []
    for s, (base, x0, U) in enumerate(problem_draws(robot, seed, states, N)):
        rng = generator(seed, "frame", s)
        pin.framesForwardKinematics(robot.model, data, x0[: robot.nq])
        M = data.oMf[fid]
        lever = max(0.1, float(np.linalg.norm(M.translation - data.oMi[1].translation)))
        targets = []
        for _ in range(N + 1):
            axis = rng.normal(size=3)
            R = pin.exp3(rng.uniform(0.0, 1.0) * axis / np.linalg.norm(axis))
            targets.append(pin.SE3(M.rotation @ R, M.translation + rng.uniform(-0.3, 0.3, 3)))
        w = np.concatenate([rng.uniform(0.5, 2.0, 3) / lever**2, rng.uniform(0.5, 2.0, 3)])
        cost = FramePoseCost(robot, frame, targets, base.Q, frame_weight=w, frame_terminal_weight=2.0 * w,
                             x_goal=base.x_goal, P=base.P, R_u=base.R_u)
        out.append((cost, x0, U))
    return out


def frame_rows(robot: Robot, discs: dict[str, Discretization], seed: int, states: int, N: int,
               safety: float) -> list[DerivativeRow]:
    """``dJ/dU`` of the frame problems on the Euler paths of ``discs`` that step alike (no costate
    rows: those difference tails of the horizon, and the targets are one per step of the whole)."""
    alike = {p: d for p, d in discs.items() if p != "generated"}
    return problem_rows(robot, alike, "euler", seed, states, N, safety, costates=False,
                        draws=frame_draws(robot, seed, states, N), label="frame pose")
