"""The planar three-link biped of Section V-B (Grizzle, Abba, Plestan 2001).

Model (``nvc_pin/urdf/biped3link.urdf``): ``q = [x_hip, z_hip, q1, q2, q3]`` [m, m, rad, rad, rad],
``v`` the rates. ``q1``, ``q2`` (legs) and ``q3`` (torso) are absolute angles about ``+y``
(the hip is on two prismatic joints); a positive angle turns ``+z`` towards ``+x``, the
walking direction. Leg 1 is *always the stance leg*: its toe (frame ``toe1``) is held by
the stance contact, and at touchdown of ``toe2`` the reset swaps the leg coordinates.
Inputs ``u = [u_s, u_m]`` [N m]: the motor between torso and stance leg, and between torso
and swing leg (``tau_leg = u``, ``tau_torso = -u``), ``|u| <= 30``.

Paper coordinates ``[theta_s, theta_m, theta_t, x_hip, y_hip]`` and rates (Table II):

==================  ==========  ==============================================
paper               ours        meaning of a positive value
==================  ==========  ==============================================
``theta_s``         ``q1``      stance toe behind the hip (hip ahead of the foot)
``theta_m``         ``-q2``     swing toe ahead of the hip (leg swung forward)
``theta_t``         ``q3``      torso leaning forward
``x_hip, y_hip``    ``x, z``    hip position, ``y_hip`` is the height
==================  ==========  ==============================================

Why these signs: with them ``x_d = [pi/8, pi/8, pi/18, ...]`` is the symmetric
touchdown posture of a 0.77 m stride (stance foot ``sin(pi/8)`` behind, swing foot
``sin(pi/8)`` ahead of the hip, both on the ground) with the torso leaning 10 degrees
forward: "drive the swing leg forward and lean the torso slightly forward". With the same
sign on both legs ``x_d`` would put both legs parallel, a posture that cannot walk. The
velocity targets ``[1, 1, 0, 0, 0]`` carry zero weight in Table II's ``Q``; they map the same
way (``v1 = 1``, ``v2 = -1``).
"""

from __future__ import annotations

import os

import numpy as np

from ...dynamics.hybrid import HybridDiscretization, LeggedHybridSystem
from ...exceptions import InvalidParameter
from ...model.catalogue import project_urdf
from ...model.robot import Robot
from ...ocp.cost import QuadraticCost
from ...ocp.problem import ControlProblem

URDF_PATH = project_urdf("biped3link")

#: Table II, biped column
TABLE_II = {
    "Q": [10.0, 350.0, 350.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    "R": [0.1, 0.1],
    "horizon": 1.0,
    "duration": 10.0,
    "ts": 0.01,
    "u_max": 30.0,
    "x_d": [np.pi / 8, np.pi / 8, np.pi / 18, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0],
}

#: sign of each paper coordinate in ours, and where it lives in ``q`` (``[x, z, q1, q2, q3]``)
_PAPER_INDEX = np.array([2, 3, 4, 0, 1])
_PAPER_SIGN = np.array([1.0, -1.0, 1.0, 1.0, 1.0])

STANCE_FRAME, SWING_FRAME = "toe1", "toe2"
LEG_JOINTS = ("leg1", "leg2")


def make_robot(urdf: str | os.PathLike | None = None, u_max: float = 30.0) -> Robot:
    """The biped as a :class:`~nvc_pin.model.robot.Robot` with its two torso-leg motors.

    ``B`` (5, 2): ``u_s`` acts on ``q1`` and (reacted) on ``q3``, ``u_m`` on ``q2`` and ``q3``.
    """
    B = np.zeros((5, 2))
    B[2, 0], B[4, 0] = 1.0, -1.0
    B[3, 1], B[4, 1] = 1.0, -1.0
    robot = Robot.from_urdf(urdf or URDF_PATH, actuation=B, u_min=-u_max, u_max=u_max, name="biped3link")
    robot.input_names = ("u_stance", "u_swing")
    return robot


#: how the stance is computed: the contact solve of the floating model, or the chain pinned at the toe
STANCES = ("contact", "pinned")


def make_system(robot: Robot, min_lead: float = 0.05, backward: bool = False,
                stance: str = "contact") -> LeggedHybridSystem:
    """Stance contact at ``toe1``, touchdown of ``toe2`` on ``z = 0``, legs swapped at impact;
    ``backward``: a backward step counts as a touchdown too (:class:`~nvc_pin.dynamics.hybrid.guard.FootGuard`);
    ``stance``: ``"contact"`` (``pin.constraintDynamics``, the reference) or ``"pinned"`` (the same
    dynamics on the chain pinned at the toe, :class:`~nvc_pin.systems.biped.pinned.PinnedStance`)."""
    if stance not in STANCES:
        raise InvalidParameter("stance", stance, f"one of {STANCES}")
    dynamics = None
    if stance == "pinned":
        from .pinned import PinnedStance

        dynamics = PinnedStance(robot)
    return LeggedHybridSystem(
        robot.model, robot.actuation, STANCE_FRAME, SWING_FRAME, [LEG_JOINTS], ground_height=0.0, min_lead=min_lead,
        backward=backward, stance=dynamics,
    )


def make_hybrid_discretization(
    robot: Robot,
    dt: float = 0.01,
    scheme: str = "euler",
    substeps: int = 1,
    min_lead: float = 0.05,
    backend: str = "auto",
    backward: bool = False,
    stance: str = "contact",
) -> HybridDiscretization:
    """The hybrid step map: ``"euler"`` for the controller's model, ``"rk4"`` for a plant;
    ``backend``: ``"auto"`` the compiled loops when they built (same numbers to rounding), ``"python"``
    the Python path, ``"compiled"`` the compiled loops or
    :class:`~nvc_pin.exceptions.NativeUnavailable` (see
    :class:`~nvc_pin.dynamics.hybrid.discretization.HybridDiscretization`);
    ``backward``: backward steps count as touchdowns, ``stance``: how the stance is computed
    (:func:`make_system`)."""
    return HybridDiscretization(
        robot, dt, make_system(robot, min_lead, backward, stance), scheme=scheme, substeps=substeps, backend=backend
    )


def from_paper(x_paper) -> np.ndarray:
    """Our state (10,) from the paper's ``[theta_s, theta_m, theta_t, x_hip, y_hip]`` + rates."""
    xp = np.asarray(x_paper, dtype=float)
    q = np.zeros(5)
    v = np.zeros(5)
    q[_PAPER_INDEX] = _PAPER_SIGN * xp[:5]
    v[_PAPER_INDEX] = _PAPER_SIGN * xp[5:]
    return np.concatenate([q, v])


def to_paper(X) -> np.ndarray:
    """The paper's coordinates of our state(s): (10,) or (K, 10)."""
    X = np.asarray(X, dtype=float)
    q, v = X[..., :5], X[..., 5:]
    return np.concatenate([_PAPER_SIGN * q[..., _PAPER_INDEX], _PAPER_SIGN * v[..., _PAPER_INDEX]], axis=-1)


def paper_weights(w_paper) -> np.ndarray:
    """A diagonal weight on the paper's coordinates, in our tangent ordering (10,)."""
    w = np.asarray(w_paper, dtype=float)
    out = np.zeros(10)
    out[_PAPER_INDEX] = w[:5]
    out[5 + _PAPER_INDEX] = w[5:]
    return out


def standing_state() -> np.ndarray:
    """Standing at rest: legs together (both toes at the origin), torso upright, hip at 1 m."""
    return np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def make_problem(
    robot: Robot | None = None,
    horizon: float = 1.0,
    dt: float = 0.01,
    discretization: HybridDiscretization | None = None,
) -> ControlProblem:
    """Table II's problem: ``Q = diag(10, 350, 350, 0, ...)`` on the paper's coordinates,
    goal ``x_d``, horizon ``T`` [s] (paper 1.0), step ``dt = ts`` [s] (0.01)."""
    robot = robot or make_robot()
    Q = np.diag(paper_weights(TABLE_II["Q"]))
    cost = QuadraticCost(robot, Q, x_goal=from_paper(TABLE_II["x_d"]))
    disc = discretization or make_hybrid_discretization(robot, dt)
    return ControlProblem(robot, cost, horizon, dt, discretization=disc)


def feet(robot: Robot, x) -> tuple[np.ndarray, np.ndarray]:
    """World positions (3,) [m] of the stance (``toe1``) and swing (``toe2``) feet."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(x, float)[:5])
    return (
        data.oMf[model.getFrameId(STANCE_FRAME)].translation.copy(),
        data.oMf[model.getFrameId(SWING_FRAME)].translation.copy(),
    )
