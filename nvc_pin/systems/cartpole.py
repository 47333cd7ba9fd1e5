"""The cart-pole of Section V-A with the paper's Table II parameters.

State ``x = (x_c, cos theta, sin theta, xdot_c, thetadot)`` (``hinge`` is continuous);
tangent ordering ``(x_c, theta, xdot_c, thetadot)``, so the paper's
``Q = diag(2, 0, 3, 0) 1e4`` on ``(x_c, xdot_c, theta, thetadot)`` is
``diag(2e4, 3e4, 0, 0)`` here. ``theta = 0`` is upright.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..control import NVC, NVCSettings
from ..dynamics.discretization import make_discretization
from ..model.catalogue import project_urdf
from ..model.robot import Robot
from ..ocp.cost import QuadraticCost
from ..ocp.problem import ControlProblem
from ..ocp.terminal_value import lqr_terminal_weight
from ..sim.closed_loop import SimulationResult


@dataclass
class CartPoleParams:
    """Table II (cart pendulum) and the NVC settings that go with it.

    The defaults are the *robust* setting, the one that inverts on plants other than the
    controller's model (a finer integrator, MuJoCo, changed masses, sensor noise):
    ``T = 1 s`` with an LQR terminal value (:mod:`nvc_pin.ocp.terminal_value`), a control cost
    ``R_u`` and :meth:`NVCSettings.robust() <nvc_pin.control.nvc_settings.NVCSettings.robust>`
    (eq. (8) with ``gamma = 1`` on the pre-stabilised rollout, up to three iterations per control
    step, a line search of up to 25 halvings whose second candidate is interpolated). :meth:`paper`
    is Table II's setting (``T = 2.2 s``, no terminal or control cost,
    :meth:`NVCSettings.paper() <nvc_pin.control.nvc_settings.NVCSettings.paper>` on the open-loop
    rollout), which inverts only when the plant is its own model.

    Attributes:
        Q_paper: weights on ``(x_c, xdot_c, theta, thetadot)``.
        horizon: ``T`` [s]; ts: control period = step [s]; duration: ``t_f`` [s].
        u_max: force limit [N]; theta0: initial angle [rad].
        R_u: control cost [cost/(N^2 s)] in ``J`` (``None``: none, as in Table II).
        terminal_R: ``None`` (no terminal cost, Table II) or the control weight [cost/(N^2 s)]
            of the LQR whose cost-to-go at the upright goal is the terminal weight ``P``.
        generated: the discretization's ``generated`` (:class:`~nvc_pin.SemiImplicitEuler`):
            ``"auto"`` runs the rollouts and the derivatives on the cart-pole's generated step
            (compiled once, about a second) when it can be made.
        nvc: NVC's settings (:class:`~nvc_pin.control.nvc_settings.NVCSettings`; the limits are
            ``+-u_max``). Its ``R``, ``gamma``, ``k`` and ``max_backtracks`` also set the baselines'
            (:func:`controller_params`).
    """

    Q_paper: tuple = (2e4, 0.0, 3e4, 0.0)
    horizon: float = 1.0
    ts: float = 0.005
    duration: float = 15.0
    u_max: float = 20.0
    theta0: float = np.pi
    R_u: float | None = 0.2
    terminal_R: float | None = 0.2
    generated: bool | str = "auto"
    nvc: NVCSettings = field(default_factory=NVCSettings.robust)

    @classmethod
    def paper(cls, **changes) -> CartPoleParams:
        """Table II verbatim (``T = 2.2 s``, ``Q`` only) with
        :meth:`NVCSettings.paper() <nvc_pin.control.nvc_settings.NVCSettings.paper>` (open-loop
        rollout, ``gamma = 0.003``, ``k = 0.5``, 12 halvings, one iteration and the step memory)."""
        base = dict(horizon=2.2, R_u=None, terminal_R=None, nvc=NVCSettings.paper())
        base.update(changes)
        return cls(**base)

    def as_dict(self) -> dict:
        """JSON-ready parameters, NVC's settings under ``"nvc"`` (:meth:`NVCSettings.as_dict`)."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "nvc"}
        d["Q_paper"] = list(d["Q_paper"])
        d["nvc"] = self.nvc.as_dict()
        return d


def cartpole_robot(u_max: float = 20.0) -> Robot:
    """``urdf/cartpole.urdf`` with the cart force on ``slider`` limited to ``+-u_max`` [N]."""
    return Robot.from_urdf(project_urdf("cartpole"), ["slider"], u_min=-u_max, u_max=u_max)


def tangent_weights(Q_paper) -> np.ndarray:
    """Paper ordering ``(x_c, xdot_c, theta, thetadot)`` -> tangent ``(x_c, theta, xdot_c, thetadot)``."""
    qx, qxd, qth, qthd = (float(w) for w in Q_paper)
    return np.array([qx, qth, qxd, qthd])


def cartpole_problem(params: CartPoleParams | None = None, robot: Robot | None = None) -> ControlProblem:
    """The Table II problem: ``Q`` on the upright goal, horizon ``T``, ``dt = ts``."""
    p = params or CartPoleParams()
    robot = robot or cartpole_robot(p.u_max)
    Q = np.diag(tangent_weights(p.Q_paper))
    goal = robot.state({"hinge": 0.0})
    disc = make_discretization(robot, p.ts, "euler", generated=p.generated)
    P = None if p.terminal_R is None else lqr_terminal_weight(disc, goal, Q, p.terminal_R)
    cost = QuadraticCost(robot, Q=Q, x_goal=goal, P=P, R_u=p.R_u)
    return ControlProblem(robot, cost, p.horizon, p.ts, discretization=disc)


#: the paper's Table II controller settings for each baseline (same R, gamma where they apply)
def controller_params(name: str, p: CartPoleParams) -> dict:
    """Constructor arguments of ``name`` on the cart-pole with ``p`` (limits ``+-u_max``)."""
    kw: dict = {"u_min": -p.u_max, "u_max": p.u_max}
    if name == "nvc":
        kw["settings"] = p.nvc
    elif name == "sac":
        kw.update(R=p.nvc.R, gamma=p.nvc.gamma)
    elif name in ("gd", "cg"):
        kw.update(k=p.nvc.k, max_backtracks=p.nvc.max_backtracks)
    return kw


def cartpole_controller(name: str, p: CartPoleParams | None = None, Q_paper=None, **overrides):
    """A controller by name (:func:`~nvc_pin.control.registry.make_controller`) on the cart-pole
    problem of ``p`` (default :class:`CartPoleParams`, the robust setting; ``CartPoleParams.paper()``
    for Table II's) with that setting's options for it (:func:`controller_params`), limits
    ``+-u_max``; ``Q_paper`` replaces ``p.Q_paper``, ``overrides`` go to the constructor."""
    from ..control.registry import make_controller

    p = p or CartPoleParams()
    if Q_paper is not None:
        p = replace(p, Q_paper=tuple(float(q) for q in Q_paper))
    problem = cartpole_problem(p)
    kw = controller_params(name, p)
    kw.update(overrides)
    return make_controller(name, problem, **kw)


def cartpole_nvc(params: CartPoleParams | None = None, **overrides) -> NVC:
    """NVC on the cart-pole problem of ``params`` (:func:`cartpole_controller` ``("nvc", ...)``)."""
    return cartpole_controller("nvc", params, **overrides)


def initial_state(robot: Robot, theta0: float) -> np.ndarray:
    """Cart at 0, pole at ``theta0`` [rad], at rest."""
    return robot.state({"hinge": float(theta0)})


def paper_state(X: np.ndarray) -> np.ndarray:
    """States (K, 5) -> the paper's ``(x_c, xdot_c, theta, thetadot)`` with theta wrapped to (-pi, pi]."""
    X = np.atleast_2d(X)
    return np.column_stack([X[:, 0], X[:, 3], np.arctan2(X[:, 2], X[:, 1]), X[:, 4]])


def inverted_mask(X: np.ndarray) -> np.ndarray:
    """Per state: ``|theta| < 0.1`` rad, ``|thetadot| < 0.5`` rad/s and ``|x_c| < 0.5`` m."""
    P = paper_state(X)
    return (np.abs(P[:, 2]) < 0.1) & (np.abs(P[:, 3]) < 0.5) & (np.abs(P[:, 0]) < 0.5)


def inversion_outcome(result: SimulationResult, window: float = 1.0) -> dict:
    """``success`` (inverted over the last ``window`` seconds) and ``converged_at`` [s]:
    the first time after which the pendulum stays inverted to the end (``None`` if never)."""
    ok = inverted_mask(result.states)
    t = result.times
    converged_at = None
    if ok[-1] and not result.diverged:
        bad = np.flatnonzero(~ok)
        i = 0 if bad.size == 0 else bad[-1] + 1
        converged_at = float(t[i])
    last = t >= t[-1] - window - 1e-9
    success = bool(not result.diverged and t[-1] >= window and ok[last].all())
    return {"success": success, "converged_at": converged_at if success else None}
