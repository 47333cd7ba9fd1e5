"""NVC's problem for an arm's tool task, chosen from the model: :func:`arm_task`.

The tool frame's pose against a target (:class:`~nvc_pin.ocp.frame_cost.FramePoseCost`) on top of
the reach's choices (:func:`~nvc_pin.systems.reach.reach_problem` to the inverse kinematics' posture
of the first target: the bandwidth from the effort limits, the step from the fastest mode, the
horizon, the control cost in acceleration units, the rollout gains, NVC's settings):

* **Frame weights in the posture's units.** A tool error of ``d`` metres is about ``d / L`` rad of
  the joints, ``L`` the lever from the first joint's origin to the tool at the goal, so the
  position weight is ``FRAME_WEIGHT / L^2`` [1/(m^2 s)] and the orientation's ``FRAME_WEIGHT``
  [1/(rad^2 s)], in units of the reach's position weight per joint: the task's bandwidth is about
  ``FRAME_WEIGHT^(1/4)`` times the reach's.
* **The soft wall at the position limits** is the reach's times ``FRAME_WEIGHT`` too, as stiff
  against the task as the reach's is against the posture: with the reach's own, a z1 joint whose
  goal lay 0.05 rad inside its limit overshot it by 0.011 rad (1 of 20 random poses).
* **Step from the task's fastest mode.** The continuous LQR at the goal with the frame term's
  Gauss-Newton block (and the reach's control cost) has a spectral radius ``omega_task``; when
  ``omega_task dt`` exceeds the reach's :data:`~nvc_pin.systems.reach.STEP_RESOLUTION`, the step
  becomes the next of the reach's choices that resolves it (unless ``dt`` is given).
* **The posture is a light regulariser** towards the inverse kinematics' posture of the target:
  its position weight times :data:`POSTURE_SHARE` (it picks the null space of a redundant arm and
  does not pull the tool off its target, since both agree there), its velocity weight the reach's
  (damping). The joints that do not move the tool (a hand's fingers) are held as stiffly as the
  tool, their position weight ``FRAME_WEIGHT`` times the reach's: with the reach's own, the Panda's
  light fingers slid 2 cm in fast moves (their force is priced as the acceleration it gives them),
  past their limits.
* **Terminal weight** ``P``: the discrete LQR cost-to-go at that posture with the frame term's
  Gauss-Newton block added to the running weight, in posture coordinates, so the horizon ends the
  way the terminal policy assumes. The frame term itself has no terminal weight.
* **Gains** from the Gauss-Newton model along the nominal (:meth:`~nvc_pin.ocp.frame_cost.FramePoseCost.gain_weights`).
* **A moving target** (a path, a slider): before each update the controller samples the target at
  the horizon's nodes, and moves the posture reference to the inverse kinematics of the horizon's
  last target (warm started) and the joint velocity of the target's motion there, with its gravity
  torque as the control reference (:class:`~.controller.ArmTaskNVC`). The running velocity weight
  is then :data:`MOVING_VELOCITY_SHARE` of the reach's: a weight towards rest holds the tool back
  (on a 0.5 Hz circle of 5 cm, the Panda's tool stayed where it started). NVC then makes
  :data:`MOVING_ITERATIONS` iteration per update (the target changes at every update anyway).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...model.robot import Robot
from ...ocp.frame_cost import FramePoseCost, FramePoseTerm, frame_id
from ...ocp.problem import ControlProblem
from ...ocp.terminal_value import lqr_terminal_weight
from ..reach.cost import limit_wall
from ..reach.postures import check_within_limits, configuration
from ..reach.problem import closed_loop_radius, linearisation, reach_problem
from ..reach.settings import STEP_CHOICES, STEP_RESOLUTION
from .kinematics import IKSolution, idle_joints, ready_posture, solve_ik, tool_frame
from .targets import PoseTarget, Target

#: the frame term's weight, in units of the reach's position weight per joint (1 left the Panda's
#: tool 24 mm behind a 0.5 Hz circle of 5 cm, 10 at 9.6 mm, 100 at 2.4 mm RMS)
FRAME_WEIGHT = 100.0
#: the posture's position weight over the reach's
POSTURE_SHARE = 0.01
#: the running velocity weight over the reach's when the target moves
MOVING_VELOCITY_SHARE = 0.0
#: NVC's iterations per update when the target moves (the Panda's tool on a 0.5 Hz circle of 5 cm:
#: 2.15 mm RMS with one, 2.40 mm with the reach's three, at half the time)
MOVING_ITERATIONS = 1
#: shortest lever [m] of the frame weights
MIN_LEVER = 0.1
#: the inverse kinematics of a target must reach it within these [m, rad]
IK_POSITION_TOL, IK_ANGLE_TOL = 1e-4, 1e-3
#: random first guesses of the inverse kinematics after the start's
IK_RESTARTS = 20


class ArmTask(NamedTuple):
    """What :func:`arm_task` returns.

    Attributes:
        problem: the :class:`~nvc_pin.ocp.problem.ControlProblem` (its cost a ``FramePoseCost``).
        target: the :class:`~.targets.Target`; frame: the tool frame's name.
        controller_kwargs: the controller's arguments (``u_goal``, ``K_goal``, ``settings``, the
            limits and the first plan); reach: the reach problem the settings came from.
        x_start: the start at rest; q_goal: the inverse kinematics' posture of the first target.
        weights: ``{"frame_position", "frame_orientation", "lever", "posture_share"}``.
    """

    problem: ControlProblem
    target: Target
    frame: str
    controller_kwargs: dict
    reach: object
    x_start: np.ndarray
    q_goal: np.ndarray
    weights: dict

    def controller(self, **overrides):
        """A fresh :class:`~.controller.ArmTaskNVC` (``overrides`` as ``Reach.controller``'s)."""
        from .controller import ArmTaskNVC

        kw = {**self.controller_kwargs, **overrides}
        return ArmTaskNVC(self, kw)

    def describe(self) -> str:
        """The task's choices in words (the reach's lines follow)."""
        w = self.weights
        return "\n".join([
            f"tool frame {self.frame!r}; target: {self.target.describe()}",
            f"frame weights {w['frame_position']:.3g} /m^2 on position, {w['frame_orientation']:.3g} /rad^2 on "
            f"orientation (lever {w['lever']:.3f} m from the first joint); posture regulariser "
            f"{w['posture_share']:g} x the reach's position weight, towards the inverse kinematics of the target "
            f"(a hand's joints {w['frame_weight']:g} x); the task's fastest mode {w['task_mode']:.3g} rad/s",
            f"NVC: {self.controller_kwargs['settings'].iterations} iteration(s) per update"
            + (" (a moving target)" if self.target.moves else ""),
            self.reach.settings.describe(),
        ])


def _lever(robot: Robot, fid: int, q: np.ndarray) -> float:
    """Distance [m] from the first joint's origin to the frame at ``q``, at least :data:`MIN_LEVER`."""
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    return max(MIN_LEVER, float(np.linalg.norm(d.oMf[fid].translation - d.oMi[1].translation)))


def target_posture(robot: Robot, frame: str, pose: pin.SE3, q0: np.ndarray, what: str = "target",
                   hint: np.ndarray | None = None) -> IKSolution:
    """The inverse kinematics' posture of ``pose``: from ``hint`` (a posture known to hold the tool
    there, e.g. the one a random target was made from) or ``q0`` first, then from :data:`IK_RESTARTS`
    random postures inside the limits (seed 0), the converged one nearest ``q0``.

    Raises:
        InvalidParameter: a pose the arm cannot reach inside its limits (names how far it stayed).
    """
    model = robot.model
    data = model.createData()
    first = q0 if hint is None else np.asarray(hint, dtype=float)
    best = solve_ik(robot, frame, pose, first, rest=q0, position_tol=1e-7, angle_tol=1e-7, data=data)
    if not _reached(best):
        rng = np.random.default_rng(0)
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        ok = np.isfinite(lo) & np.isfinite(hi)
        found = []
        for _ in range(IK_RESTARTS):
            q = pin.neutral(model)
            q[ok] = rng.uniform(lo[ok], hi[ok])
            sol = solve_ik(robot, frame, pose, q, rest=q0, position_tol=1e-7, angle_tol=1e-7, data=data)
            if _reached(sol):
                found.append(sol)
            elif sol.position + sol.angle < best.position + best.angle:
                best = sol
        if found:
            best = min(found, key=lambda s: float(np.linalg.norm(pin.difference(model, q0, s.q))))
    if not _reached(best):
        p = pose.translation
        raise InvalidParameter(what, f"({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m",
                               f"a pose the tool {frame!r} reaches inside the joint limits (the closest posture "
                               f"found stays {best.position * 1e3:.1f} mm and {np.degrees(best.angle):.1f} deg away)")
    return best


def _reached(sol: IKSolution) -> bool:
    return sol.position <= IK_POSITION_TOL and sol.angle <= IK_ANGLE_TOL


def _task_weights(robot: Robot, frame: str, target: Target, qg, q0, frame_weight: float, posture_share: float,
                  reach_options: dict):
    """``(reach, w (6,), lever, Q, Q_model, omega_task)``: the reach to ``qg``, the frame weights, the
    running posture weight, the LQR model's running weight with the frame's Gauss-Newton block and
    the spectral radius of that LQR's closed loop at the goal [rad/s] (see the module)."""
    reach = reach_problem(robot, qg, q0, **reach_options)
    base, s, nv = reach.problem.cost_model, reach.settings, robot.nv
    lever = _lever(robot, frame_id(robot, frame), qg)
    w = np.array([frame_weight * s.q_weight / lever**2] * 3 + [frame_weight * s.q_weight] * 3)
    Q = base.Q.copy()
    share = np.full(nv, posture_share)
    share[[iv for _, iv in idle_joints(robot, frame, qg)]] = frame_weight  # a hand's joints: as stiff as the tool
    Q[:nv, :nv] *= np.sqrt(np.outer(share, share))
    if target.moves:  # no pull towards rest: the path's own velocity is in the terminal reference
        Q[nv:, nv:] *= MOVING_VELOCITY_SHARE
    Q_model = Q.copy()
    Q_model[:nv, :nv] += FramePoseTerm(robot, frame, w, 0.0).running_hessian(qg, target.pose_at(0.0))
    A, B = linearisation(robot, qg, np.zeros(nv), np.asarray(s.u_goal, dtype=float))
    return reach, w, lever, Q, Q_model, closed_loop_radius(A, B, Q_model, base.R_u)


def arm_task(robot: Robot, target: Target | pin.SE3, frame: str | None = None, start_q=None, *,
             frame_weight: float = FRAME_WEIGHT, posture_share: float = POSTURE_SHARE, target_q=None,
             **reach_options) -> ArmTask:
    """The problem and controller that bring ``robot``'s tool ``frame`` to ``target`` (see the module).

    Args:
        robot: a fixed-base arm.
        target: a :class:`~.targets.Target` (a pose, a path) or one ``pin.SE3``.
        frame: the tool frame's name; default :func:`~.kinematics.tool_frame`.
        start_q: the start posture (default :func:`~.kinematics.ready_posture`).
        frame_weight: :data:`FRAME_WEIGHT`; posture_share: :data:`POSTURE_SHARE`.
        target_q: a posture that puts the tool on the first target, the inverse kinematics' first
            guess (:func:`target_posture`'s ``hint``).
        **reach_options: :func:`~nvc_pin.systems.reach.reach_problem`'s (``dt``, ``horizon``,
            ``bandwidth``, ``u_max``, ``generated``).

    Raises:
        FrameNotFound: an unknown frame; InvalidParameter: a target the arm cannot reach, a robot that
        is not a fixed-base arm, a bad weight (and the reach's errors).
    """
    if isinstance(target, pin.SE3):
        target = PoseTarget(target)
    if not isinstance(target, Target):
        raise InvalidParameter("target", type(target).__name__, "a pinocchio.SE3 or an nvc_pin.systems.arm Target")
    if not robot.is_flat:
        raise InvalidParameter("robot", robot.name, "a fixed-base arm (revolute, prismatic and continuous joints)")
    frame = tool_frame(robot) if frame is None else robot.model.frames[frame_id(robot, frame)].name
    q0 = ready_posture(robot, frame) if start_q is None else configuration(robot, start_q, "start_q")
    check_within_limits(robot, q0, "start_q")
    if not (np.isfinite(frame_weight) and frame_weight > 0):
        raise InvalidParameter("frame_weight", frame_weight, "a positive number")
    if not (np.isfinite(posture_share) and posture_share >= 0):
        raise InvalidParameter("posture_share", posture_share, "a number >= 0")
    qg = target_posture(robot, frame, target.pose_at(0.0), q0, hint=target_q).q.copy()
    for iq, _ in idle_joints(robot, frame, qg):  # the fingers stay where they start
        qg[iq] = q0[iq]
    args = (robot, frame, target, qg, q0, frame_weight, posture_share)
    reach, w, lever, Q, Q_model, fastest = _task_weights(*args, reach_options)
    if "dt" not in reach_options:
        step = reach.problem.dt
        finer = [c for c in STEP_CHOICES if c <= step and fastest * c <= STEP_RESOLUTION]
        choice = finer[0] if finer else STEP_CHOICES[-1]
        if choice < step:
            reach, w, lever, Q, Q_model, fastest = _task_weights(*args, {**reach_options, "dt": choice})
    base, s = reach.problem.cost_model, reach.settings
    disc, dt = reach.problem.discretization, reach.problem.dt
    u_goal = np.asarray(s.u_goal, dtype=float)
    x_goal = reach.x_goal
    P = lqr_terminal_weight(disc, x_goal, Q_model, base.R_u, u_goal=u_goal)
    cost = FramePoseCost(robot, frame, target.pose_at(0.0), Q, frame_weight=w, frame_terminal_weight=0.0,
                         x_goal=x_goal, P=P, R_u=base.R_u, u_ref=u_goal,
                         wall=limit_wall(robot, s.limit_weight * frame_weight))
    problem = ControlProblem(robot, cost, reach.problem.horizon, dt, discretization=disc)
    cost.set_targets(target.poses(0.0, dt, problem.N + 1), problem.N + 1)
    _, A, B = disc.step_jacobians(x_goal, u_goal)
    K_goal = -np.linalg.solve(dt * base.R_u + B.T @ P @ B, B.T @ P @ A)
    kwargs = {**reach.controller_kwargs, "K_goal": K_goal}
    if target.moves:
        kwargs["settings"] = kwargs["settings"].replace(iterations=MOVING_ITERATIONS)
    weights = {"frame_position": float(w[0]), "frame_orientation": float(w[3]), "lever": lever,
               "posture_share": float(posture_share), "task_mode": fastest, "frame_weight": float(frame_weight)}
    return ArmTask(problem, target, frame, kwargs, reach, reach.x_start, qg, weights)
