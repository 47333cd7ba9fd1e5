"""The cart-pole of Section V-A with the paper's Table II parameters.

State ``x = (x_c, cos theta, sin theta, xdot_c, thetadot)`` (``hinge`` is continuous);
tangent ordering ``(x_c, theta, xdot_c, thetadot)``, so the paper's
``Q = diag(2, 0, 3, 0) 1e4`` on ``(x_c, xdot_c, theta, thetadot)`` is
``diag(2e4, 3e4, 0, 0)`` here. ``theta = 0`` is upright.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .controllers import NVC
from .cost import QuadraticCost
from .problem import ControlProblem
from .robot import Robot
from .robots import project_urdf
from .simulate import SimulationResult


@dataclass
class CartPoleParams:
    """Table II (cart pendulum) plus the NVC parameters the paper leaves open.

    Attributes:
        Q_paper: weights on ``(x_c, xdot_c, theta, thetadot)``.
        R: NVC metric [1/N^2].
        horizon: ``T`` [s]; ts: control period = step [s]; duration: ``t_f`` [s].
        u_max: force limit [N]; theta0: initial angle [rad].
        gamma, k, max_backtracks: eq. (8) and Algorithm I (not given by the paper for the
            cart-pole; chosen on measurements, see the README).
        step_memory, grow_ratio: start each line search at the last accepted step, one step
            longer when that step achieved at least ``grow_ratio`` of its predicted decrease
            (:class:`~nvc_pin.controllers.NVC`); ``step_memory=False`` is Algorithm I verbatim.
        generated: the discretization's ``generated`` (:class:`~nvc_pin.SemiImplicitEuler`):
            ``"auto"`` runs the plant, the rollouts and the derivatives on the cart-pole's
            generated step (compiled once, about a second) when it can be made.
    """

    Q_paper: tuple = (2e4, 0.0, 3e4, 0.0)
    R: float = 0.2
    horizon: float = 2.2
    ts: float = 0.005
    duration: float = 15.0
    u_max: float = 20.0
    theta0: float = np.pi
    gamma: float = 0.003
    k: float = 0.5
    max_backtracks: int = 12
    step_memory: bool = True
    grow_ratio: float = 0.6
    generated: bool | str = "auto"

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        d = asdict(self)
        d["Q_paper"] = list(d["Q_paper"])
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
    if p.generated:
        from . import native

        native.load_together(["euler_sweeps", "codegen"])  # a first run compiles both at the same time
    robot = robot or cartpole_robot(p.u_max)
    cost = QuadraticCost(robot, Q=tangent_weights(p.Q_paper), x_goal=robot.state({"hinge": 0.0}))
    return ControlProblem(robot, cost, p.horizon, p.ts, generated=p.generated)


def cartpole_nvc(params: CartPoleParams | None = None, **overrides) -> NVC:
    """NVC on the Table II problem."""
    p = params or CartPoleParams()
    problem = cartpole_problem(p)
    kw = dict(R=p.R, gamma=p.gamma, k=p.k, max_backtracks=p.max_backtracks, u_min=-p.u_max, u_max=p.u_max,
              step_memory=p.step_memory, grow_ratio=p.grow_ratio)
    kw.update(overrides)
    return NVC(problem, **kw)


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
