"""The LQR terminal value (nvc_pin.ocp.terminal_value): the stabilising DARE solution, checked
on the cart-pole upright, the double pendulum upright (driven at both joints, and at the second
joint only) and the UR5 at a posture; the typed error when no stabilising solution exists.

Measured figures these tolerances come from (the Riccati residual's largest entry relative to
``max |P|``; AMD EPYC, OpenBLAS): cart-pole with its own weights 9.9e-15 (Euler) and 1.8e-14 (RK4),
double pendulum 1.3e-15, double pendulum driven at its second joint 1.3e-15 after the Newton
corrections (2.6e-12 as SciPy returns it), UR5 3.7e-15 (Euler) and 3.3e-15 (RK4): the bound 1e-13
is 5.7x the largest. Closed-loop spectral radii 0.98876 .. 0.99005; smallest eigenvalue of ``P``
relative to its largest 2.4e-6 .. 9.6e-3.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin import Robot, make_discretization
from nvc_pin.exceptions import InvalidParameter, NoStabilisingSolution
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.ocp.terminal_value import closed_loop_radius, lqr_terminal_weight, riccati_residual
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, tangent_weights

RESIDUAL = 1e-13  # relative to max |P| (see the module notes)


def _gravity_input(robot: Robot, x: np.ndarray) -> np.ndarray:
    """The input that holds ``x``'s posture at rest: ``B u = g(q)`` (least squares)."""
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), x[: robot.nq])
    return np.linalg.lstsq(robot.actuation, g, rcond=None)[0]


def _cartpole(scheme: str):
    p = CartPoleParams(generated=False)
    problem = cartpole_problem(p)
    robot = problem.robot
    disc = problem.discretization if scheme == "euler" else make_discretization(robot, p.ts, "rk4")
    return disc, robot.state({"hinge": 0.0}), np.diag(tangent_weights(p.Q_paper)), p.terminal_R, None


def _double_pendulum(actuated):
    robot = Robot.from_example_robot_data("double_pendulum", actuated, load_visuals=False)
    goal = robot.state({"joint1": 0.0, "joint2": 0.0})  # upright: A has an eigenvalue 1.22 at 10 ms
    return make_discretization(robot, 0.01, "euler"), goal, np.eye(4), 0.1, _gravity_input(robot, goal)


def _ur5(scheme: str):
    robot = Robot.from_example_robot_data("ur5", load_visuals=False)
    goal = np.concatenate([[0.5, -1.0, 1.0, 0.0, 0.5, 0.0], np.zeros(6)])
    return make_discretization(robot, 0.01, scheme), goal, 10.0 * np.eye(12), 0.01, _gravity_input(robot, goal)


CASES = {
    "cartpole-euler": lambda: _cartpole("euler"),
    "cartpole-rk4": lambda: _cartpole("rk4"),
    "double_pendulum": lambda: _double_pendulum(None),
    "double_pendulum-joint2": lambda: _double_pendulum(["joint2"]),
    "ur5-euler": lambda: _ur5("euler"),
    "ur5-rk4": lambda: _ur5("rk4"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_terminal_weight_is_the_stabilising_riccati_solution(case):
    disc, goal, Q, R, u_goal = CASES[case]()
    robot, dt = disc.robot, disc.dt
    P = lqr_terminal_weight(disc, goal, Q, R, u_goal=u_goal)
    _, A, B = disc.step_jacobians(goal, np.zeros(robot.nu) if u_goal is None else u_goal)
    Qd, Rd = dt * Q, dt * R * np.eye(robot.nu)  # the weights of one step
    assert np.abs(riccati_residual(A, B, Qd, Rd, P)).max() < RESIDUAL * np.abs(P).max()
    assert np.array_equal(P, P.T)
    np.linalg.cholesky(P)  # positive definite (raises otherwise)
    assert np.linalg.eigvalsh(P).min() > 1e-7 * np.abs(P).max()  # measured >= 2.4e-6
    assert np.abs(np.linalg.eigvals(A)).max() > 1.0  # an unstable goal: the terminal value matters
    assert closed_loop_radius(A, B, Rd, P) < 1.0


def test_the_cartpole_problem_uses_it():
    p = CartPoleParams(generated=False)
    problem = cartpole_problem(p)
    disc, goal, Q, R, _ = _cartpole("euler")
    assert np.array_equal(problem.cost_model.P, lqr_terminal_weight(disc, goal, Q, R))


def _cartpole_robot(**actuation) -> Robot:
    return Robot.from_urdf(project_urdf("cartpole"), u_min=-20, u_max=20, **actuation)


@pytest.mark.parametrize(
    "actuation, upright",
    [
        ({"actuation": np.zeros((2, 1))}, True),
        ({"actuation": np.zeros((2, 1))}, False),
        ({"actuated_joints": ["hinge"]}, True),
    ],
    ids=["zero-actuation-upright", "zero-actuation-hanging", "hinge-driven"],
)
def test_a_mode_no_input_moves_is_a_typed_error(actuation, upright):
    """No input at all, or a torque at the hinge only: the cart-pole's horizontal momentum (mostly
    the slider's velocity: the cart is 10x the bob) is a mode at eigenvalue 1 that no input
    changes. SciPy raises a bare ``LinAlgError`` ("Failed to find a finite solution")."""
    robot = _cartpole_robot(**actuation)
    disc = make_discretization(robot, 0.005, "euler")
    goal = robot.state({"hinge": 0.0 if upright else np.pi})
    with pytest.raises(NoStabilisingSolution, match=r"inputs cannot change \(.*slider velocity.*stabilisable") as err:
        lqr_terminal_weight(disc, goal, np.diag([2e4, 3e4, 1.0, 1.0]), 0.2)
    assert err.value.cause == "inputs" and abs(err.value.eigenvalue - 1.0) < 1e-6
    assert isinstance(err.value, InvalidParameter)  # what the function raised before, still caught


def test_a_mode_q_does_not_see_is_a_typed_error():
    """No weight on the cart's position: SciPy returned a ``P`` whose closed loop leaves the cart
    where it drifts (spectral radius 1.0), and the terminal value was not stabilising."""
    robot = _cartpole_robot(actuated_joints=["slider"])
    disc = make_discretization(robot, 0.005, "euler")
    with pytest.raises(
        NoStabilisingSolution, match=r"Q gives no weight to the motion along \(1.00 slider position\)"
    ) as err:
        lqr_terminal_weight(disc, robot.state({"hinge": 0.0}), np.diag([0.0, 3e4, 1.0, 1.0]), 0.2)
    assert err.value.cause == "weights" and err.value.spectral_radius == pytest.approx(1.0, abs=1e-12)
    assert "detectable" in str(err.value)
