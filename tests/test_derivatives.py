"""Derivatives against central finite differences on the manifold (pin.integrate perturbations).

Robots: the cart-pole (prismatic + continuous joint), example-robot-data's double pendulum and
UR5, and Solo-12 (free-flyer quaternion base); several random states each, fixed seeds.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.dynamics.continuous import Dynamics
from nvc_pin.dynamics.discretization import RK4, SemiImplicitEuler
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem

H = 1e-6


def fd_state_jacobian(f, S_in, S_out, x, y0, ndx):
    """Central differences of x -> f(x) (-) y0 along tangent directions of x."""
    cols = []
    for i in range(ndx):
        e = np.zeros(ndx)
        e[i] = H
        cols.append((S_out(y0, f(S_in(x, e))) - S_out(y0, f(S_in(x, -e)))) / (2 * H))
    return np.array(cols).T


def rel_err(A, B):
    return np.abs(A - B).max() / max(1.0, np.abs(B).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_aba_derivatives_match_finite_differences(robot, seed):
    rng = np.random.default_rng(seed)
    S = StateManifold(robot)
    dyn = Dynamics(robot)
    x = S.random_state(rng)
    q, v = x[: robot.nq], x[robot.nq :]
    u = rng.normal(size=robot.nu)
    a, A, Bv, M = dyn.derivatives(q, v, u)
    fd_q = np.array(
        [(dyn.acceleration(pin.integrate(robot.model, q, H * e), v, u)
          - dyn.acceleration(pin.integrate(robot.model, q, -H * e), v, u)) / (2 * H) for e in np.eye(robot.nv)]
    ).T
    fd_v = np.array([(dyn.acceleration(q, v + H * e, u) - dyn.acceleration(q, v - H * e, u)) / (2 * H)
                     for e in np.eye(robot.nv)]).T
    fd_u = np.array([(dyn.acceleration(q, v, u + H * e) - dyn.acceleration(q, v, u - H * e)) / (2 * H)
                     for e in np.eye(robot.nu)]).T
    assert np.allclose(a, dyn.acceleration(q, v, u), atol=1e-12)
    assert rel_err(A, fd_q) < 1e-6
    assert rel_err(Bv, fd_v) < 1e-6
    assert rel_err(M, fd_u) < 1e-6


@pytest.mark.parametrize("scheme", [SemiImplicitEuler, RK4])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_jacobians_match_finite_differences(robot, scheme, seed):
    rng = np.random.default_rng(seed)
    S = StateManifold(robot)
    D = scheme(robot, 0.01)
    x = S.random_state(rng)
    u = rng.normal(size=robot.nu)
    xn, Fx, Fu = D.step_jacobians(x, u)
    # the derivative pass and plain ABA agree to rounding (relative to the state's size)
    assert np.abs(S.difference(xn, D.step(x, u))).max() < 1e-12 * max(1.0, np.abs(xn).max())
    FDx = fd_state_jacobian(lambda y: D.step(y, u), S.integrate, S.difference, x, xn, robot.ndx)
    FDu = np.array(
        [(S.difference(xn, D.step(x, u + H * e)) - S.difference(xn, D.step(x, u - H * e))) / (2 * H)
         for e in np.eye(robot.nu)]
    ).T
    assert rel_err(Fx, FDx) < 1e-7
    assert rel_err(Fu, FDu) < 1e-7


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
    cost = QuadraticCost(robot, Q=rng.uniform(0.5, 2.0, robot.ndx), x_goal=S.random_state(rng, 0.0),
                         P=rng.uniform(0.5, 2.0, robot.ndx), R_u=0.05)
    return ControlProblem(robot, cost, horizon=N * 0.01, dt=0.01, scheme=scheme), S


@pytest.mark.parametrize("scheme", ["euler", "rk4"])
@pytest.mark.parametrize("seed", [0, 1])
def test_value_and_gradient_match_finite_differences(robot, scheme, seed):
    rng = np.random.default_rng(100 + seed)
    problem, S = _problem(robot, rng, scheme)
    x0 = S.random_state(rng, 0.3)
    U = _controls(robot, rng, problem.N)
    J, G = problem.value_and_gradient(x0, U)
    assert J == pytest.approx(problem.cost(x0, U), rel=1e-12)
    FD = np.zeros_like(G)
    for k in range(problem.N):
        for i in range(robot.nu):
            Up, Um = U.copy(), U.copy()
            Up[k, i] += H
            Um[k, i] -= H
            FD[k, i] = (problem.cost(x0, Up) - problem.cost(x0, Um)) / (2 * H)
    assert np.abs(G - FD).max() / np.abs(FD).max() < 1e-5


def test_costates_are_state_gradients(robot, rng):
    """rho[k] = dJ/dx_k: perturbing x0 along the tangent changes J by rho[0]."""
    problem, S = _problem(robot, rng)
    x0 = S.random_state(rng, 0.3)
    U = _controls(robot, rng, problem.N)
    sol = problem.adjoint(x0, U)
    fd = np.array([(problem.cost(S.integrate(x0, H * e), U) - problem.cost(S.integrate(x0, -H * e), U)) / (2 * H)
                   for e in np.eye(robot.ndx)])
    assert np.abs(sol.rho[0] - fd).max() / np.abs(fd).max() < 1e-5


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
