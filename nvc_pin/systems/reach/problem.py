"""NVC's settings for a reach, chosen from the model: :func:`reach_problem`.

* **Weights in acceleration units.** With the acceleration metric ``A_u = (M^-1 B)^T (M^-1 B)``
  at the goal, the control cost is ``R_u = r A_u`` on ``u - u_goal`` (:class:`~.cost.ReachCost`,
  ``u_goal`` the goal's gravity torque): a torque on a light wrist costs what the same joint
  acceleration costs on a heavy shoulder. An LQR on ``qdd = a`` with ``Q = diag(q, q_v)`` and
  ``r = q / omega^4``, ``q_v = 2 q / omega^2`` is critically damped at ``omega``: every joint
  gets the same closed-loop bandwidth, whatever its inertia.
* **Bandwidth from the effort limits.** ``omega`` is :data:`BANDWIDTH`, lowered until every input
  can produce the move's acceleration ``omega^2 |B^T M dq|`` with :data:`EFFORT_SHARE` of what its
  effort limit leaves beside the gravity torque, at the start and at the goal.
* **Step from the fastest mode.** The control period ``dt`` is also the step of NVC's model (the
  semi-implicit Euler step of :class:`~nvc_pin.ocp.problem.ControlProblem`). It is the largest of
  :data:`STEP_CHOICES` with ``omega_fast dt <= STEP_RESOLUTION``, ``omega_fast`` the largest
  spectral radius of the continuous linearisations: the terminal policy's closed loop at the goal
  (LQR with ``Q, R_u``), the rollout gains' closed loop at the goal and at the start (LQR with
  ``Q, W``), and the open loop mid-way at the move's peak velocity. The fast modes are those of
  short links under gravity (about ``sqrt(g / (2 r_g))``, ``r_g`` a link's radius of gyration; an
  unstable one's LQR mirror is as fast) and of coupling: a link's mass alone does not speed its
  dynamics up, since mass and inertia scale together. Measured on 20 random Panda goals
  (``omega_fast`` 12.7-17.5 rad/s): with a resolution of 0.2 (10 ms for all) 3 diverge, with 0.14
  (5 ms above 14 rad/s) none.
* **Horizon** ``T = HORIZON_SPAN / omega`` within [:data:`HORIZON_MIN`, :data:`HORIZON_MAX`] (0.5 s
  at ``omega = 4``; 0.25 s lost 8 of 20 random Panda goals), with the discrete LQR cost-to-go at
  the goal as the terminal weight ``P`` (:mod:`nvc_pin.ocp.terminal_value`).
* **Robust NVC** (:data:`REACH_NVC`). Eq. (8) and Algorithm I on the pre-stabilised rollout (``rollout="feedback"``,
  gains weight ``W = FEEDBACK_FACTOR r diag(A_u)``: gentle), ``gamma = 0.1``, 3 iterations, 25
  halvings, gains every 10 steps; eq. (8)'s metric ``R = METRIC_SCALE R_u``, the control cost's
  own (``p^T R^-1 p`` is then mostly >> 1: the update's size is set by ``alpha_d = -gamma J``, its
  shape by ``A_u``); and the terminal policy at each shift (:mod:`nvc_pin.control.terminal_policy`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg import solve_continuous_are

from ...control import NVC
from ...control.terminal_policy import TerminalPolicy
from ...dynamics.discretization import make_discretization
from ...exceptions import InvalidParameter
from ...model.manifold import StateManifold
from ...model.robot import Robot
from ...ocp.problem import ControlProblem
from ...ocp.terminal_value import lqr_terminal_weight
from ...validation import positive_float
from .cost import ReachCost
from .postures import check_within_limits, configuration, joint_scales, start_posture
from .settings import (
    BANDWIDTH,
    EFFORT_SHARE,
    FEEDBACK_FACTOR,
    HORIZON_MAX,
    HORIZON_MIN,
    HORIZON_SPAN,
    LIMIT_FACTOR,
    METRIC_SCALE,
    REACH_NVC,
    STEP_CHOICES,
    STEP_RESOLUTION,
    ReachSettings,
)

__all__ = [
    "BANDWIDTH", "EFFORT_SHARE", "FEEDBACK_FACTOR", "HORIZON_MAX", "HORIZON_MIN", "HORIZON_SPAN", "LIMIT_FACTOR",
    "METRIC_SCALE", "REACH_NVC", "STEP_CHOICES", "STEP_RESOLUTION", "Reach", "ReachSettings", "default_effort_limits",
    "reach_problem",
]

class Reach(NamedTuple):
    """What :func:`reach_problem` returns.

    Attributes:
        problem: the :class:`~nvc_pin.ocp.problem.ControlProblem` (its cost a :class:`~.cost.ReachCost`).
        controller_kwargs: the controller's arguments after ``problem``: the terminal policy's
            ``u_goal`` and ``K_goal`` (:class:`~nvc_pin.control.terminal_policy.TerminalPolicy`),
            ``settings`` = ``settings.nvc``, the limits and the first plan.
        settings: the :class:`ReachSettings`.
        x_start, x_goal: start and goal states at rest (nq+nv,).
    """

    problem: ControlProblem
    controller_kwargs: dict
    settings: ReachSettings
    x_start: np.ndarray
    x_goal: np.ndarray

    def controller(self, **overrides) -> NVC:
        """A fresh controller: :class:`~nvc_pin.control.NVC` on the feedback rollout with the terminal
        policy, from :attr:`controller_kwargs` updated by ``overrides`` (NVC's options among them change
        ``settings``: ``reach.controller(gamma=0.2)``)."""
        kw = {**self.controller_kwargs, **overrides}
        policy = TerminalPolicy(self.problem, kw.pop("u_goal"), kw.pop("K_goal"))
        return NVC(self.problem, kw.pop("settings", None), terminal_policy=policy, **kw)


def default_effort_limits(robot: Robot) -> np.ndarray:
    """The robot's ``u_max`` (nu,) [N m or N]; an unstated (infinite) one becomes twice the largest
    gravity torque over eight random configurations (seed 0), at least 1."""
    hi = np.asarray(robot.u_max, dtype=float).copy()
    if np.all(np.isfinite(hi)):
        return hi
    m, d = robot.model, robot.model.createData()
    S, rng = StateManifold(robot), np.random.default_rng(0)
    g = max(float(np.abs(robot.actuation.T @ pin.computeGeneralizedGravity(m, d, S.random_state(rng)[: robot.nq])).max())
            for _ in range(8))
    return np.where(np.isfinite(hi), hi, max(1.0, 2.0 * g))


def _dof_joint(robot: Robot, i: int) -> str:
    """The name of the joint that owns velocity index ``i``."""
    for name, j in zip(robot.joint_names, list(robot.model.joints)[1:]):
        if j.idx_v <= i < j.idx_v + j.nv:
            return name
    return f"dof {i}"


def _gravity_input(robot: Robot, q: np.ndarray, what: str | None = None) -> np.ndarray:
    """The input (nu,) whose ``B u`` best matches the gravity torque at ``q``; with ``what``, an
    :class:`InvalidParameter` when ``B u`` cannot match it (an unactuated joint under gravity)."""
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    u = np.linalg.lstsq(robot.actuation, g, rcond=None)[0]
    residual = g - robot.actuation @ u
    i = int(np.argmax(np.abs(residual)))
    if what is not None and abs(residual[i]) > 1e-6 * max(1.0, float(np.abs(g).max())):
        raise InvalidParameter(what, np.round(q, 6).tolist(), "a posture the actuated joints hold at rest (gravity "
                               f"acts on the unactuated joint {_dof_joint(robot, i)!r} with {residual[i]:.4g} N m or N)")
    return u


def _mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def linearisation(robot: Robot, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A, B)`` of ``d/dt (q, v) = (v, a(q, v, B u))`` on the tangent space (flat robots)."""
    m, d, nv = robot.model, robot.model.createData(), robot.nv
    pin.computeABADerivatives(m, d, q, v, robot.actuation @ u)
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    A[nv:, :nv] = d.ddq_dq
    A[nv:, nv:] = d.ddq_dv
    Minv = np.triu(d.Minv) + np.triu(d.Minv, 1).T
    return A, np.vstack([np.zeros((nv, robot.nu)), Minv @ robot.actuation])


def closed_loop_radius(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> float:
    """Spectral radius [rad/s] of ``A - B K`` for the continuous LQR with weights ``Q, R``."""
    try:
        S = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return float(np.abs(np.linalg.eigvals(A)).max())
    return float(np.abs(np.linalg.eigvals(A - B @ np.linalg.solve(R, B.T @ S))).max())


def _effort_limits(robot: Robot, u_max) -> np.ndarray:
    if u_max is None:
        return default_effort_limits(robot)
    try:
        hi = np.broadcast_to(np.asarray(u_max, dtype=float), (robot.nu,)).copy()
    except (TypeError, ValueError):
        hi = np.array([np.nan])
    if hi.shape != (robot.nu,) or not np.all(np.isfinite(hi)) or np.any(hi <= 0):
        raise InvalidParameter("u_max", np.asarray(u_max).tolist(), f"a positive number or {robot.nu} positive numbers")
    return hi


def _bandwidth(robot, hi, dq, postures) -> tuple[float, str]:
    """:data:`BANDWIDTH` lowered by the effort limits (see the module), and what lowered it.

    Raises:
        InvalidParameter: a goal whose gravity torque an input cannot hold (a start that it cannot
            hold only does not lower the bandwidth).
    """
    omega, by = BANDWIDTH, ""
    for q, u_g, where in postures:
        need = np.abs(robot.actuation.T @ _mass_matrix(robot, q) @ dq)
        room = hi - np.abs(u_g)
        bad = np.flatnonzero(room <= 0)
        if bad.size and where == "goal":
            i = int(bad[0])
            raise InvalidParameter("goal_q", np.round(q, 6).tolist(),
                                   f"a posture whose gravity torque the effort limits hold (input "
                                   f"{robot.input_names[i]!r} needs {abs(u_g[i]):.4g}, its limit is {hi[i]:.4g})")
        for i in np.flatnonzero((need > 1e-12) & (room > 0)):
            w = math.sqrt(EFFORT_SHARE * room[i] / need[i])
            if w < omega:
                omega, by = w, f"the effort limit of {robot.input_names[i]} ({hi[i]:.3g}) at the {where}"
    return omega, by


def reach_problem(
    robot: Robot,
    goal_q,
    start_q=None,
    *,
    dt: float | None = None,
    horizon: float | None = None,
    bandwidth: float | None = None,
    u_max: npt.ArrayLike | None = None,
    generated: bool | str = "auto",
) -> Reach:
    """The problem and the controller that take ``robot`` from ``start_q`` to ``goal_q`` (see the module).

    Args:
        robot: a robot with revolute, prismatic and continuous joints only (a fixed-base arm).
        goal_q: the goal posture: ``{joint: position}``, ``nv`` joint positions or ``nq`` entries
            [rad or m] (:func:`~.postures.configuration`).
        start_q: the start posture, same forms; default :func:`~.postures.start_posture`. It sets the
            first plan (its gravity torque) and the move the bandwidth allows for.
        dt: control period [s]; default from the fastest mode.
        horizon: ``T`` [s], a whole number of steps; default ``HORIZON_SPAN / omega`` in
            [:data:`HORIZON_MIN`, :data:`HORIZON_MAX`] rounded to whole steps.
        bandwidth: ``omega`` [rad/s]; default :data:`BANDWIDTH` lowered by the effort limits.
        u_max: input limits, a scalar or (nu,) [N m or N]; default :func:`default_effort_limits`.
        generated: the model's generated step (:class:`~nvc_pin.dynamics.discretization.SemiImplicitEuler`):
            ``"auto"`` compiles it on the first use of a model (seconds; cached) when it can.

    Returns:
        A :class:`Reach`: ``problem, controller_kwargs, settings, x_start, x_goal``; ``reach.controller()``
        builds the controller.

    Raises:
        JointLimitError: a goal or start outside a joint's position limits (names the joint and limits).
        InvalidParameter: a robot with a free-flyer or spherical joint, a goal the actuated joints cannot
            hold at rest (gravity on an unactuated joint, or beyond an effort limit), or a bad step,
            horizon, bandwidth or limit.
        JointNotFound: an unknown joint in a posture given by name.
    """
    qg, q0 = _postures(robot, goal_q, start_q)
    hi, u_goal, u_start, dq, omega, limited_by = _limits_and_bandwidth(robot, qg, q0, u_max, bandwidth)
    w = _Weights.at(robot, omega, qg)
    fastest, where = _fastest_mode(robot, w, qg, q0, dq, omega, u_goal, u_start)
    step, T = _step_and_horizon(fastest, omega, dt, horizon)
    x_goal = np.concatenate([qg, np.zeros(robot.nv)])
    disc = make_discretization(robot, step, "euler", generated=generated)
    P, K_goal = _terminal_policy(disc, x_goal, u_goal, w)
    limit_weight = LIMIT_FACTOR * w.q
    cost = ReachCost(robot, Q=w.Q, x_goal=x_goal, P=P, R_u=w.R_u, u_ref=u_goal, limit_weight=limit_weight)
    problem = ControlProblem(robot, cost, T, step, discretization=disc)
    settings = ReachSettings(
        dt=step, horizon=problem.horizon, bandwidth=omega, bandwidth_limit=limited_by, fastest_mode=fastest,
        fastest_where=where, q_weight=w.q, v_weight=w.v, accel_weight=w.r, feedback_factor=FEEDBACK_FACTOR,
        metric_scale=METRIC_SCALE, limit_weight=limit_weight, nvc=REACH_NVC.replace(R=METRIC_SCALE * w.R_u,
                                                                                    feedback_weight=w.W),
        u_max=tuple(hi.tolist()), u_goal=tuple(u_goal.tolist()), u_start=tuple(u_start.tolist()), generated=generated,
        given=tuple(k for k, v in (("dt", dt), ("horizon", horizon), ("bandwidth", bandwidth), ("u_max", u_max))
                    if v is not None),
    )
    kwargs = dict(u_goal=u_goal, K_goal=K_goal, settings=settings.nvc, u_min=-hi, u_max=hi, U_init=np.tile(u_start, (problem.N, 1)))
    return Reach(problem, kwargs, settings, np.concatenate([q0, np.zeros(robot.nv)]), x_goal)


def _postures(robot: Robot, goal_q, start_q) -> tuple[np.ndarray, np.ndarray]:
    """``(q_goal, q_start)`` (nq,) of a flat robot, both within the position limits."""
    if not robot.is_flat:
        raise InvalidParameter("robot", robot.name, "a robot with only revolute, prismatic and continuous joints "
                                                    "(a fixed-base arm; the feedback rollout needs a flat manifold)")
    qg = configuration(robot, goal_q, "goal_q")
    check_within_limits(robot, qg, "goal_q")
    q0 = start_posture(robot) if start_q is None else configuration(robot, start_q, "start_q")
    check_within_limits(robot, q0, "start_q")
    return qg, q0


def _limits_and_bandwidth(robot: Robot, qg: np.ndarray, q0: np.ndarray, u_max, bandwidth: float | None):
    """``(u_max, u_goal, u_start, dq, omega, limited_by)``: the input limits (nu,), the gravity inputs at
    the goal and the start clipped to them, the move ``q_goal (-) q_start`` (nv,), the bandwidth [rad/s]
    and what lowered it (see the module)."""
    hi = _effort_limits(robot, u_max)
    u_goal, u_start = _gravity_input(robot, qg, "goal_q"), _gravity_input(robot, q0)
    dq = pin.difference(robot.model, q0, qg)
    if bandwidth is None:
        omega, limited_by = _bandwidth(robot, hi, dq, [(qg, u_goal, "goal"), (q0, u_start, "start")])
    else:
        omega, limited_by = positive_float(bandwidth, "bandwidth"), ""
    return hi, np.clip(u_goal, -hi, hi), np.clip(u_start, -hi, hi), dq, omega, limited_by


def _terminal_policy(disc, x_goal: np.ndarray, u_goal: np.ndarray, w: _Weights) -> tuple[np.ndarray, np.ndarray]:
    """``(P, K_goal)``: the discrete LQR cost-to-go at the goal (2nv, 2nv) and its gain (nu, 2nv)."""
    P = lqr_terminal_weight(disc, x_goal, w.Q, w.R_u, u_goal=u_goal)
    _, A, B = disc.step_jacobians(x_goal, u_goal)
    return P, -np.linalg.solve(disc.dt * w.R_u + B.T @ P @ B, B.T @ P @ A)


class _Weights(NamedTuple):
    """The weights in acceleration units (see the module): ``q``, ``v`` [per joint scale], ``r`` of
    ``R_u = r A_u``, the running weight ``Q`` (2nv, 2nv), ``R_u`` (nu, nu) and the gains' ``W`` (nu,)."""

    q: float
    v: float
    r: float
    Q: np.ndarray
    R_u: np.ndarray
    W: np.ndarray

    @classmethod
    def at(cls, robot: Robot, omega: float, qg: np.ndarray) -> _Weights:
        """The weights of bandwidth ``omega`` [rad/s] with the acceleration metric at the goal ``qg``."""
        nv = robot.nv
        scale = joint_scales(robot)
        q_w, v_w, r = 1.0, 2.0 / omega**2, 1.0 / omega**4
        Q = np.diag(np.concatenate([np.full(nv, q_w), np.full(nv, v_w)]) / np.tile(scale, 2) ** 2)
        MinvB = np.linalg.solve(_mass_matrix(robot, qg), robot.actuation) / scale[:, None]  # [rad-equivalent / s^2 per u]
        A_u = MinvB.T @ MinvB
        A_u = 0.5 * (A_u + A_u.T)
        return cls(q_w, v_w, r, Q, r * A_u, FEEDBACK_FACTOR * r * np.diag(A_u))


def _fastest_mode(robot: Robot, w: _Weights, qg, q0, dq, omega: float, u_goal, u_start) -> tuple[float, str]:
    """``(omega_fast, where)``: the largest spectral radius [rad/s] of the linearisations the module lists."""
    zero = np.zeros(robot.nv)
    Ag, Bg = linearisation(robot, qg, zero, u_goal)
    A0, B0 = linearisation(robot, q0, zero, u_start)
    Am, _ = linearisation(robot, pin.integrate(robot.model, q0, 0.5 * dq), dq * omega / math.e, 0.5 * (u_goal + u_start))
    modes = [(closed_loop_radius(Ag, Bg, w.Q, w.R_u), "the terminal policy's loop at the goal"),
             (closed_loop_radius(Ag, Bg, w.Q, np.diag(w.W)), "the rollout gains' loop at the goal"),
             (closed_loop_radius(A0, B0, w.Q, np.diag(w.W)), "the rollout gains' loop at the start"),
             (float(np.abs(np.linalg.eigvals(Am)).max()), "the open loop mid-way at the peak velocity")]
    return max(modes, key=lambda m: m[0])


def _step_and_horizon(fastest: float, omega: float, dt: float | None, horizon: float | None) -> tuple[float, float]:
    """``(dt, T)`` [s]: the given ones, else the largest of :data:`STEP_CHOICES` that resolves the fastest
    mode and ``HORIZON_SPAN / omega`` within the bounds, in whole steps."""
    if dt is None:
        step = next((s for s in STEP_CHOICES if fastest * s <= STEP_RESOLUTION), STEP_CHOICES[-1])
    else:
        step = positive_float(dt, "dt")
    if horizon is None:
        T = max(1, round(min(max(HORIZON_SPAN / omega, HORIZON_MIN), HORIZON_MAX) / step)) * step
    else:
        T = positive_float(horizon, "horizon")
    return step, T
