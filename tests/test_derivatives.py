"""Derivatives against central finite differences on the manifold, through the checker a user runs
on their own robot (:func:`nvc_pin.check_derivatives`): each entry within a tolerance set by the
differences' own truncation and rounding floor (:mod:`nvc_pin.checks.fd`).

Robots: the cart-pole (prismatic + continuous joint), example-robot-data's double pendulum and
UR5, and Solo-12 (free-flyer quaternion base); several random states each, fixed seeds.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin import check_derivatives
from nvc_pin.dynamics.continuous import Dynamics
from nvc_pin.dynamics.discretization import RK4, SemiImplicitEuler
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem

#: the largest err / tol a correct derivative may show: the tolerance is the floor times
#: SAFETY = 10, so a difference whose error is all truncation sits at 0.1; measured at most 0.30
#: over these robots, seeds 0-5 and OPENBLAS_CORETYPE Haswell and SkylakeX (README)
WELL_BELOW_ONE = 0.5


def _assert_passed(report, expected: set[str]) -> None:
    """Every row passed, well below its tolerance, and the rows ``expected`` are among them."""
    assert expected <= {r.quantity for r in report.rows}, report.format()
    assert report.passed, report.format()
    assert report.worst.ratio < WELL_BELOW_ONE, report.format()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_aba_derivatives_match_finite_differences(robot, seed):
    _assert_passed(check_derivatives(robot, seed=seed, only=["aba"]), {"aba da/dq", "aba da/dv", "aba da/du"})


def test_the_derivative_pass_computes_aba(robot, rng):
    """``Dynamics.derivatives``'s acceleration is ``pin.aba``'s (the checker compares its Jacobians)."""
    dyn, S = Dynamics(robot), StateManifold(robot)
    for _ in range(3):
        x, u = S.random_state(rng), rng.normal(size=robot.nu)
        q, v = x[: robot.nq], x[robot.nq :]
        a, a_aba = dyn.derivatives(q, v, u)[0], dyn.acceleration(q, v, u)
        assert np.abs(a - a_aba).max() <= 1e-12 * max(1.0, np.abs(a_aba).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_jacobians_match_finite_differences(robot, seed):
    """Euler's per-step reference and its horizon sweeps (Python; compiled and generated where they
    build), and RK4."""
    report = check_derivatives(robot, seed=seed, only=["steps"])
    _assert_passed(
        report, {f"euler {f} ({p})" for f in ("F_x", "F_u") for p in ("reference", "python")} | {"rk4 F_x", "rk4 F_u"}
    )


@pytest.mark.parametrize("scheme", [SemiImplicitEuler, RK4])
def test_the_derivative_step_is_the_plain_step(robot, scheme, rng):
    """``step_jacobians``'s state equals ``step``'s to rounding (relative to the state's size)."""
    S, D = StateManifold(robot), scheme(robot, 0.01)
    for _ in range(3):
        x, u = S.random_state(rng), rng.normal(size=robot.nu)
        xn = D.step_jacobians(x, u)[0]
        assert np.abs(S.difference(xn, D.step(x, u))).max() < 1e-12 * max(1.0, np.abs(xn).max())


@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_and_costates_match_finite_differences(robot, seed):
    """``dJ/dU`` and the costates of a problem with random weights, Euler and RK4."""
    report = check_derivatives(robot, seed=seed, only=["gradients"])
    _assert_passed(report, {"dJ/dU (euler, python)", "costates (euler, python)", "dJ/dU (rk4)"})


def test_value_is_the_cost_the_line_search_compares(robot, rng):
    problem, S = _problem(robot, rng)
    x0 = S.random_state(rng, 0.3)
    U = _controls(robot, rng, problem.N)
    J, _ = problem.value_and_gradient(x0, U)
    assert J == pytest.approx(problem.cost(x0, U), rel=1e-12)


def test_feedback_gradient_on_flat_robots(robot):
    """The pre-stabilised rollout's ``dJ/dV`` (gains active, some inputs clipped), Python and
    compiled; on a free-flyer robot that row is reported as not checked, with where its gradient is
    checked instead (a quadruped's legged cost, ``legged-feedback``)."""
    report = check_derivatives(robot, only=["feedback"])
    if robot.is_flat:
        _assert_passed(report, {"feedback dJ/dV (python)"})
    else:
        assert report.rows == () and any("legged-feedback" in s for s in report.skipped)


@pytest.mark.parametrize("seed", range(6))
def test_err_over_tol_stays_far_below_one_across_seeds(seed):
    """Solo-12's Euler ``F_x`` sat at 72 % of a fixed tolerance; with the floor-based one every step
    row of the free-flyer robot stays far below 1 over seeds (and BLAS kernels, README)."""
    from tests.conftest import load_robot

    report = check_derivatives(load_robot("solo12"), seed=seed, only=["steps"])
    _assert_passed(report, {"euler F_x (reference)"})


def test_fast_sweep_equals_slow_reference(robot, rng):
    """The batched Euler sweeps agree with the per-step reference to rounding."""
    S = StateManifold(robot)
    D = SemiImplicitEuler(robot, 0.01)
    x0 = S.random_state(rng, 0.5)
    U = _controls(robot, rng, 7)
    X, Fx, Fu = (a.copy() for a in D.rollout_jacobians(x0, U))
    Xr = D.rollout(x0, U).copy()
    x = x0
    for k in range(7):
        xn, A, B = D.step_jacobians(x, U[k])
        assert np.allclose(A, Fx[k], rtol=1e-12, atol=1e-12)
        assert np.allclose(B, Fu[k], rtol=1e-12, atol=1e-12)
        x = xn
        assert np.abs(S.difference(x, X[k + 1])).max() < 1e-12 * max(1.0, np.abs(x).max())
    assert np.abs(X - Xr).max() < 1e-12 * max(1.0, np.abs(X).max())


def test_flat_models_have_identity_integrate_jacobians(robot, rng):
    """The fast path's assumption: for flat joint types dIntegrate is the identity."""
    S = StateManifold(robot)
    x = S.random_state(rng)
    dq = rng.normal(size=robot.nv)
    J0 = pin.dIntegrate(robot.model, x[: robot.nq], dq, pin.ARG0)
    J1 = pin.dIntegrate(robot.model, x[: robot.nq], dq, pin.ARG1)
    identity = np.allclose(J0, np.eye(robot.nv), atol=1e-14) and np.allclose(J1, np.eye(robot.nv), atol=1e-14)
    assert identity == robot.is_flat


def test_vectorized_errors_equal_pin_difference(robot, rng):
    S = StateManifold(robot)
    xg = S.random_state(rng)
    X = np.array([S.random_state(rng) for _ in range(5)])
    E = S.difference_batch(xg, X)
    for k in range(5):
        assert np.allclose(E[k], S.difference(xg, X[k]), atol=1e-12)


def _controls(robot, rng, N):
    """Random controls scaled to the robot: accelerations of order 1-10 (light legs of
    Solo-12 would otherwise reach 1e4 rad/s^2 and make J ~ 1e18, ill-conditioned)."""
    M = pin.crba(robot.model, robot.model.createData(), pin.neutral(robot.model))
    scale = float(np.sqrt(np.diag(robot.actuation.T @ M @ robot.actuation)).min())
    return scale * rng.normal(size=(N, robot.nu))


def _problem(robot, rng, scheme="euler", N=12):
    S = StateManifold(robot)
    cost = QuadraticCost(
        robot,
        Q=rng.uniform(0.5, 2.0, robot.ndx),
        x_goal=S.random_state(rng, 0.0),
        P=rng.uniform(0.5, 2.0, robot.ndx),
        R_u=0.05,
    )
    return ControlProblem(robot, cost, horizon=N * 0.01, dt=0.01, scheme=scheme), S


def test_mode_insertion_gradient_matches_needle_insertion(rng):
    """Eq. (5): inserting u_ins for a duration lambda inside step k changes J by lambda * MIG_k.

    In the discrete problem the control is held over each step, so a needle of duration
    lambda < dt in step k replaces the step's mean control by v_k + (lambda/dt)(u_ins - v_k);
    the one-sided difference quotient of J in lambda tends to the MIG (O(lambda) error)."""
    from tests.conftest import load_robot

    robot = load_robot("cartpole")
    S = StateManifold(robot)
    # the paper's control-independent objective (2): for control-affine dynamics the needle
    # then acts through the step's mean control only
    cost = QuadraticCost(robot, Q=rng.uniform(0.5, 2.0, robot.ndx), x_goal=S.random_state(rng, 0.0), P=1.0)
    problem = ControlProblem(robot, cost, horizon=0.3, dt=0.01)
    x0 = S.random_state(rng, 0.3)
    V = rng.normal(size=(problem.N, robot.nu))
    u_ins = np.array([3.0])
    mig = problem.mode_insertion_gradient(x0, V, u_ins)
    J0 = problem.cost(x0, V)
    for k in (0, 7, 29):
        quotients = []
        for lam in (1e-4, 1e-5):
            U = V.copy()
            U[k] += (lam / problem.dt) * (u_ins - V[k])
            quotients.append((problem.cost(x0, U) - J0) / lam)
        # the difference quotient converges linearly in lambda to the MIG
        assert abs(quotients[1] - mig[k]) < 0.2 * abs(quotients[0] - mig[k]) + 1e-6 * abs(mig[k])
        assert abs(quotients[1] - mig[k]) < 1e-3 * max(1.0, abs(mig[k]))
