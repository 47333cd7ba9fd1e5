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
* **Robust NVC.** Eq. (8) and Algorithm I on the pre-stabilised rollout (``rollout="feedback"``,
  gains weight ``W = FEEDBACK_FACTOR r diag(A_u)``: gentle), ``gamma = 0.1``, 3 iterations, 25
  halvings, gains every 10 steps; eq. (8)'s metric ``R = METRIC_SCALE R_u``, the control cost's
  own (``p^T R^-1 p`` is then mostly >> 1: the update's size is set by ``alpha_d = -gamma J``, its
  shape by ``A_u``); and the terminal policy at each shift (:class:`~.controller.TerminalPolicyNVC`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg import solve_continuous_are

from ...dynamics.discretization import make_discretization
from ...exceptions import InvalidParameter
from ...model.manifold import StateManifold
from ...model.robot import Robot
from ...ocp.problem import ControlProblem
from ...ocp.terminal_value import lqr_terminal_weight
from ...validation import positive_float
from .controller import TerminalPolicyNVC
from .cost import ReachCost
from .postures import check_within_limits, configuration, joint_scales, start_posture

#: Target closed-loop natural frequency [rad/s], before the effort limits lower it.
BANDWIDTH = 4.0
#: Share of (effort limit - gravity torque) the move's acceleration may take.
EFFORT_SHARE = 0.5
#: Candidate control periods [s], largest first (whole multiples of MuJoCo's 1 ms step).
STEP_CHOICES = (0.01, 0.005, 0.004, 0.002, 0.001)
#: Largest ``omega_fast dt`` (about 45 steps per period of the fastest mode; see the module).
STEP_RESOLUTION = 0.14
#: Horizon bounds [s].
HORIZON_MIN, HORIZON_MAX = 0.25, 0.5
#: Closed-loop time constants ``1 / omega`` the horizon spans.
HORIZON_SPAN = 2.0
#: Rollout gains' weight over the control cost's (the cart-pole's robust ratio, 20 / 0.2).
FEEDBACK_FACTOR = 100.0
#: Eq. (8)'s metric ``R`` over the control cost's ``R_u`` (1e-3 needed twice the line-search evaluations).
METRIC_SCALE = 1.0
#: The soft wall at the position limits over the position weight.
LIMIT_FACTOR = 1e4


@dataclass(frozen=True)
class ReachSettings:
    """The settings :func:`reach_problem` chose (see the module for why); :meth:`describe` says it in words.

    Attributes:
        dt: control period = step of NVC's semi-implicit Euler model [s].
        horizon: ``T`` [s].
        bandwidth: closed-loop natural frequency ``omega`` [rad/s].
        bandwidth_limit: what lowered ``omega`` below :data:`BANDWIDTH` (``""``: nothing).
        fastest_mode: ``omega_fast`` [rad/s]; fastest_where: the linearisation that gave it.
        q_weight, v_weight: running weights on position [1/(rad^2 s)] and velocity [s/rad^2]
            errors (prismatic joints per :data:`~.postures.PRISMATIC_SCALE` m).
        accel_weight: ``r`` of ``R_u = r A_u`` [s^3/rad^2]; feedback_factor, metric_scale,
            limit_weight: see :data:`FEEDBACK_FACTOR`, :data:`METRIC_SCALE`, :data:`LIMIT_FACTOR`.
        gamma, k, iterations, max_backtracks, gain_every: eq. (8) and Algorithm I.
        u_max: input limits (nu,) [N m or N]; u_goal, u_start: gravity torques at the goal and start.
        generated: the discretization's generated step (``"auto"``, ``True`` or ``False``).
        given: the settings the caller gave instead of the defaults (``"dt"``, ``"horizon"``,
            ``"bandwidth"``, ``"u_max"``).
    """

    dt: float
    horizon: float
    bandwidth: float
    bandwidth_limit: str
    fastest_mode: float
    fastest_where: str
    q_weight: float
    v_weight: float
    accel_weight: float
    feedback_factor: float
    metric_scale: float
    limit_weight: float
    gamma: float
    k: float
    iterations: int
    max_backtracks: int
    gain_every: int
    u_max: tuple[float, ...]
    u_goal: tuple[float, ...]
    u_start: tuple[float, ...]
    generated: bool | str
    given: tuple[str, ...] = ()

    @property
    def steps(self) -> int:
        """``N = T / dt``."""
        return int(round(self.horizon / self.dt))

    def as_dict(self) -> dict:
        """JSON-ready settings."""
        d = asdict(self)
        for key in ("u_max", "u_goal", "u_start"):
            d[key] = list(d[key])
        return d

    def describe(self) -> str:
        """What was chosen and why, one line per choice."""
        lim = f", lowered by {self.bandwidth_limit}" if self.bandwidth_limit else ""
        if "bandwidth" in self.given:
            lim = " (given)"
        step = (f"dt = {self.dt * 1e3:g} ms (given; the fastest mode is {self.fastest_mode:.3g} rad/s, "
                f"omega_fast dt = {self.fastest_mode * self.dt:.3g})" if "dt" in self.given else
                f"dt = {self.dt * 1e3:g} ms: fastest mode {self.fastest_mode:.3g} rad/s ({self.fastest_where}); the "
                f"largest of {[round(s * 1e3, 3) for s in STEP_CHOICES]} ms with omega_fast dt <= {STEP_RESOLUTION:g}")
        horizon = ("(given)" if "horizon" in self.given else
                   f"= {HORIZON_SPAN:g} / omega within [{HORIZON_MIN:g}, {HORIZON_MAX:g}] s")
        return "\n".join([
            f"bandwidth omega = {self.bandwidth:.3g} rad/s{lim}: Q = diag({self.q_weight:g} on positions, "
            f"{self.v_weight:.3g} on velocities), R_u = r A_u on u - u_goal, r = q / omega^4 = {self.accel_weight:.3g}, "
            "A_u = (M^-1 B)^T (M^-1 B): torques priced as the accelerations they cause, every joint critically damped "
            "at omega",
            step,
            f"horizon T = {self.horizon:g} s ({self.steps} steps) {horizon}; terminal weight P = the discrete LQR "
            "cost-to-go at the goal, whose step each shift appends when it adds less to J than NVC's copy of the last step",
            f"NVC: feedback rollout (gains weight {self.feedback_factor:g} r diag(A_u), new every {self.gain_every} "
            f"steps), R = {self.metric_scale:g} R_u, gamma = {self.gamma:g}, k = {self.k:g}, {self.iterations} "
            f"iterations, up to {self.max_backtracks} halvings; a soft wall at the position limits (weight "
            f"{self.limit_weight:g})",
            f"limits |u| <= {np.round(self.u_max, 3).tolist()}{' (given)' if 'u_max' in self.given else ''}; gravity "
            "torque at the goal "
            f"{np.round(self.u_goal, 3).tolist()}",
        ])


class Reach(NamedTuple):
    """What :func:`reach_problem` returns.

    Attributes:
        problem: the :class:`~nvc_pin.ocp.problem.ControlProblem` (its cost a :class:`~.cost.ReachCost`).
        controller_kwargs: the :class:`~.controller.TerminalPolicyNVC` arguments after ``problem``
            (``u_goal``, ``K_goal`` and :class:`~nvc_pin.control.NVC`'s options).
        settings: the :class:`ReachSettings`.
        x_start, x_goal: start and goal states at rest (nq+nv,).
    """

    problem: ControlProblem
    controller_kwargs: dict
    settings: ReachSettings
    x_start: np.ndarray
    x_goal: np.ndarray

    def controller(self, **overrides) -> TerminalPolicyNVC:
        """A fresh controller: :class:`~.controller.TerminalPolicyNVC` with :attr:`controller_kwargs`
        updated by ``overrides``."""
        return TerminalPolicyNVC(self.problem, **{**self.controller_kwargs, **overrides})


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


def _linearisation(robot: Robot, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A, B)`` of ``d/dt (q, v) = (v, a(q, v, B u))`` on the tangent space (flat robots)."""
    m, d, nv = robot.model, robot.model.createData(), robot.nv
    pin.computeABADerivatives(m, d, q, v, robot.actuation @ u)
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    A[nv:, :nv] = d.ddq_dq
    A[nv:, nv:] = d.ddq_dv
    Minv = np.triu(d.Minv) + np.triu(d.Minv, 1).T
    return A, np.vstack([np.zeros((nv, robot.nu)), Minv @ robot.actuation])


def _closed_loop_radius(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> float:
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
    if not robot.is_flat:
        raise InvalidParameter("robot", robot.name, "a robot with only revolute, prismatic and continuous joints "
                                                    "(a fixed-base arm; the feedback rollout needs a flat manifold)")
    qg = configuration(robot, goal_q, "goal_q")
    check_within_limits(robot, qg, "goal_q")
    q0 = start_posture(robot) if start_q is None else configuration(robot, start_q, "start_q")
    check_within_limits(robot, q0, "start_q")
    nv = robot.nv
    hi = _effort_limits(robot, u_max)
    u_goal, u_start = _gravity_input(robot, qg, "goal_q"), _gravity_input(robot, q0)
    dq = pin.difference(robot.model, q0, qg)
    if bandwidth is None:
        omega, limited_by = _bandwidth(robot, hi, dq, [(qg, u_goal, "goal"), (q0, u_start, "start")])
    else:
        omega, limited_by = positive_float(bandwidth, "bandwidth"), ""
    u_goal, u_start = np.clip(u_goal, -hi, hi), np.clip(u_start, -hi, hi)

    scale = joint_scales(robot)
    q_w, v_w, r = 1.0, 2.0 / omega**2, 1.0 / omega**4
    Q = np.diag(np.concatenate([np.full(nv, q_w), np.full(nv, v_w)]) / np.tile(scale, 2) ** 2)
    MinvB = np.linalg.solve(_mass_matrix(robot, qg), robot.actuation) / scale[:, None]  # [rad-equivalent / s^2 per u]
    A_u = MinvB.T @ MinvB
    A_u = 0.5 * (A_u + A_u.T)
    R_u = r * A_u
    W = FEEDBACK_FACTOR * r * np.diag(A_u)

    zero = np.zeros(nv)
    Ag, Bg = _linearisation(robot, qg, zero, u_goal)
    A0, B0 = _linearisation(robot, q0, zero, u_start)
    Am, _ = _linearisation(robot, pin.integrate(robot.model, q0, 0.5 * dq), dq * omega / math.e, 0.5 * (u_goal + u_start))
    modes = [(_closed_loop_radius(Ag, Bg, Q, R_u), "the terminal policy's loop at the goal"),
             (_closed_loop_radius(Ag, Bg, Q, np.diag(W)), "the rollout gains' loop at the goal"),
             (_closed_loop_radius(A0, B0, Q, np.diag(W)), "the rollout gains' loop at the start"),
             (float(np.abs(np.linalg.eigvals(Am)).max()), "the open loop mid-way at the peak velocity")]
    fastest, where = max(modes, key=lambda m: m[0])
    if dt is None:
        step = next((s for s in STEP_CHOICES if fastest * s <= STEP_RESOLUTION), STEP_CHOICES[-1])
    else:
        step = positive_float(dt, "dt")
    if horizon is None:
        T = max(1, round(min(max(HORIZON_SPAN / omega, HORIZON_MIN), HORIZON_MAX) / step)) * step
    else:
        T = positive_float(horizon, "horizon")

    x_goal = np.concatenate([qg, zero])
    disc = make_discretization(robot, step, "euler", generated=generated)
    P = lqr_terminal_weight(disc, x_goal, Q, R_u, u_goal=u_goal)
    _, A, B = disc.step_jacobians(x_goal, u_goal)
    K_goal = -np.linalg.solve(step * R_u + B.T @ P @ B, B.T @ P @ A)
    limit_weight = LIMIT_FACTOR * q_w
    cost = ReachCost(robot, Q=Q, x_goal=x_goal, P=P, R_u=R_u, u_ref=u_goal, limit_weight=limit_weight)
    problem = ControlProblem(robot, cost, T, step, discretization=disc)
    settings = ReachSettings(
        dt=step, horizon=problem.horizon, bandwidth=omega, bandwidth_limit=limited_by, fastest_mode=fastest,
        fastest_where=where, q_weight=q_w, v_weight=v_w, accel_weight=r, feedback_factor=FEEDBACK_FACTOR,
        metric_scale=METRIC_SCALE, limit_weight=limit_weight, gamma=0.1, k=0.5, iterations=3, max_backtracks=25,
        gain_every=10, u_max=tuple(hi.tolist()), u_goal=tuple(u_goal.tolist()), u_start=tuple(u_start.tolist()),
        generated=generated,
        given=tuple(k for k, v in (("dt", dt), ("horizon", horizon), ("bandwidth", bandwidth), ("u_max", u_max))
                    if v is not None),
    )
    kwargs = dict(u_goal=u_goal, K_goal=K_goal, R=METRIC_SCALE * R_u, gamma=settings.gamma, k=settings.k,
                  u_min=-hi, u_max=hi, iterations=settings.iterations, max_backtracks=settings.max_backtracks,
                  rollout="feedback", feedback_weight=W, gain_every=settings.gain_every,
                  U_init=np.tile(u_start, (problem.N, 1)))
    return Reach(problem, kwargs, settings, np.concatenate([q0, zero]), x_goal)
