"""Baselines (SAC, steepest descent, conjugate gradient, box iLQR) on a short cart-pole problem."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.cartpole import CartPoleParams, cartpole_problem, initial_state
from nvc_pin.controllers.gradient import ConjugateGradient, GradientDescent
from nvc_pin.controllers.ilqr import ILQR, box_qp
from nvc_pin.controllers.registry import controller_names, make_controller
from nvc_pin.controllers.sac import SAC
from nvc_pin.exceptions import InvalidParameter

U_MAX = 20.0


@pytest.fixture(scope="module")
def problem():
    return cartpole_problem(CartPoleParams(horizon=0.3))  # N = 60


@pytest.fixture(scope="module")
def x0(problem):
    x = initial_state(problem.robot, np.pi - 0.6)
    x[3], x[4] = 0.3, -1.0
    return x


@pytest.fixture(scope="module")
def V(problem):
    t = np.arange(problem.N) * problem.dt
    return (3.0 * np.sin(20.0 * t))[:, None]


@pytest.mark.parametrize("name", ["sac", "gd", "cg", "ilqr", "ilqr-unlimited", "nvc"])
def test_each_controller_reduces_the_cost(problem, x0, V, name):
    ctl = make_controller(name, problem, u_min=-U_MAX, u_max=U_MAX)
    kw = {"nominal": "plan"} if name == "sac" else {}
    if kw:
        ctl = SAC(problem, u_min=-U_MAX, u_max=U_MAX, **kw)
    J0 = problem.cost(x0, V)
    U, info = ctl.improve(x0, V.copy())
    assert info.accepted, info
    assert problem.cost(x0, U) < J0 - 1e-9 * J0
    assert info.J == pytest.approx(problem.cost(x0, U), rel=1e-12)
    assert np.all(np.abs(U) <= U_MAX + 1e-12)
    assert ctl.name == name


def test_registry_lists_the_valid_names(problem):
    assert controller_names() == ["nvc", "sac", "gd", "cg", "ilqr", "ilqr-unlimited"]
    with pytest.raises(InvalidParameter, match="nvc, sac, gd, cg, ilqr, ilqr-unlimited"):
        make_controller("lqr", problem)


def test_gd_direction_is_minus_the_gradient(problem, x0, V):
    gd = GradientDescent(problem, u_min=-U_MAX, u_max=U_MAX, step=2.0)
    sol = problem.adjoint(x0, V)
    np.testing.assert_array_equal(gd.direction(sol.gradient, V), -sol.gradient)
    U, info = gd.improve(x0, V.copy())
    d = -sol.gradient / np.abs(sol.gradient).max() * 2.0
    np.testing.assert_allclose(U, np.clip(V + gd.k ** info.backtracks * d, -U_MAX, U_MAX), rtol=0, atol=1e-12)


def test_cg_first_iteration_is_gd_then_conjugate(problem, x0, V):
    gd = GradientDescent(problem, u_min=-U_MAX, u_max=U_MAX)
    cg = ConjugateGradient(problem, u_min=-U_MAX, u_max=U_MAX)
    U_gd, _ = gd.improve(x0, V.copy())
    U_cg, _ = cg.improve(x0, V.copy())
    np.testing.assert_array_equal(U_cg, U_gd)
    g_prev = cg._g_prev.copy()
    g = problem.adjoint(x0, U_cg).gradient
    d = cg.direction(g, U_cg)
    beta = max(0.0, float(np.vdot(g, g - g_prev)) / float(np.vdot(g_prev, g_prev)))
    if float(np.vdot(-g + beta * -g_prev, g)) < 0:
        np.testing.assert_allclose(d, -g - beta * g_prev, rtol=1e-12, atol=0)
    assert float(np.vdot(d, g)) < 0.0


def test_sac_acts_only_when_the_mig_is_negative(problem, x0, V):
    sac = SAC(problem, u_min=-U_MAX, u_max=U_MAX, nominal="plan")
    sol = problem.adjoint(x0, V)
    U2 = np.clip(sac.optimal_action(sol.p, V, sol.J), -U_MAX, U_MAX)
    mig = sac.mode_insertion_gradient(sol.p, V, U2)
    np.testing.assert_allclose(mig, problem.mode_insertion_gradient(x0, V, U2), rtol=1e-12, atol=1e-9)
    U, info = sac.improve(x0, V.copy())
    assert info.accepted and info.extra["mig"] == pytest.approx(mig.min()) and mig.min() < 0
    changed = np.flatnonzero(np.any(U != V, axis=1))
    assert changed.size and np.all(U[changed] == U2[int(np.argmin(mig))])  # one constant action
    # the opposite action has MIG >= 0 everywhere: SAC must not act
    flipped = SAC(problem, u_min=-U_MAX, u_max=U_MAX, nominal="plan")
    flipped.optimal_action = lambda p, V_, J: V_ - (sac.optimal_action(p, V_, J) - V_)
    U, info = flipped.improve(x0, V.copy())
    assert not info.accepted and info.extra["mig"] >= 0
    np.testing.assert_array_equal(U, V)
    # at the goal, at rest, with zero default: p = 0, MIG = 0, no action
    goal = initial_state(problem.robot, 0.0)
    U, info = SAC(problem, u_min=-U_MAX, u_max=U_MAX).improve(goal, np.zeros_like(V))
    assert not info.accepted and not np.any(U)


def _linearized(problem, x0, V):
    ilqr = ILQR(problem, u_min=-U_MAX, u_max=U_MAX)
    return ilqr, ilqr.linearize(x0, V)


def test_ilqr_first_order_backward_pass_is_the_adjoint(problem, x0, V):
    ilqr, (J, X, Fx, Fu, lx, lxx) = _linearized(problem, x0, V)
    sol = problem.adjoint(x0, V)
    assert J == pytest.approx(sol.J, rel=1e-14)
    mu = 1e3
    bp = ilqr.backward_pass(V, Fx, Fu, lx, lxx, mu, second_order=False)
    np.testing.assert_allclose(bp.Vx, sol.rho, rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(bp.Qu, sol.gradient, rtol=1e-11, atol=1e-12)
    k = np.clip(-sol.gradient / mu, -U_MAX - V, U_MAX - V)
    np.testing.assert_allclose(bp.k, k, rtol=1e-12, atol=1e-15)
    assert bp.dV[0] == pytest.approx(float(np.vdot(sol.gradient, k)), rel=1e-11)  # predicted first-order change


def test_ilqr_second_order_backward_pass(problem, x0, V):
    ilqr, (J, X, Fx, Fu, lx, lxx) = _linearized(problem, x0, V)
    sol = problem.adjoint(x0, V)
    bp = ilqr.backward_pass(V, Fx, Fu, lx, lxx, 1e-4)
    N = problem.N
    np.testing.assert_allclose(bp.Vx[N], sol.rho[N], atol=1e-12)
    np.testing.assert_allclose(bp.Qu[N - 1], sol.gradient[N - 1], rtol=1e-12)  # before any gain enters
    assert np.all(np.abs(V + bp.k) <= U_MAX + 1e-12)  # box-QP feedforward within the limits
    assert bp.dV[0] < 0  # a descent step
    ref = ILQR(problem, u_min=-U_MAX, u_max=U_MAX)
    ref.fast_single_input = False  # general (box-QP) path as the reference of the scalar one
    bp_ref = ref.backward_pass(V, Fx, Fu, lx, lxx, 1e-4)
    for a, b in [(bp.k, bp_ref.k), (bp.K, bp_ref.K), (bp.Vx, bp_ref.Vx), (bp.Vxx, bp_ref.Vxx)]:
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max())


def test_ilqr_value_gradient_matches_finite_differences_of_the_lq_value(problem, x0, V):
    """With wide limits and tiny mu, V_x[0] is the gradient of the cost-to-go of the local LQ problem:
    J(x0 (+) e) under the LQ feedback policy, i.e. the rollout of the linearized system."""
    ilqr = ILQR(problem, u_min=-1e6, u_max=1e6)
    J, X, Fx, Fu, lx, lxx = ilqr.linearize(x0, V)
    bp = ilqr.backward_pass(V, Fx, Fu, lx, lxx, 1e-9)
    N, n = problem.N, Fx.shape[1]

    def lq_cost(dx0):  # the quadratic model of J around (X, V) under du = k + K dx
        dx, total = dx0.copy(), 0.0
        for kk in range(N):
            du = bp.k[kk] + bp.K[kk] @ dx
            total += lx[kk] @ dx + 0.5 * dx @ lxx[kk] @ dx
            dx = Fx[kk] @ dx + Fu[kk] @ du
        return total + lx[N] @ dx + 0.5 * dx @ lxx[N] @ dx

    h = 1e-6
    fd = np.array([(lq_cost(h * e) - lq_cost(-h * e)) / (2 * h) for e in np.eye(n)])
    np.testing.assert_allclose(bp.Vx[0], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_box_qp_matches_scipy():
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    for _ in range(5):
        A = rng.normal(size=(3, 3))
        H = A @ A.T + 0.1 * np.eye(3)
        g = 3 * rng.normal(size=3)
        lo, hi = -np.ones(3), np.ones(3)
        x, free = box_qp(H, g, lo, hi)
        ref = minimize(lambda z, H=H, g=g: 0.5 * z @ H @ z + g @ z, np.zeros(3), jac=lambda z, H=H, g=g: H @ z + g,
                       bounds=list(zip(lo, hi, strict=True)), method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
        np.testing.assert_allclose(x, ref.x, atol=1e-6)
        assert np.all(free == ((x > lo + 1e-9) & (x < hi - 1e-9)))


def test_ilqr_unlimited_reaches_lower_cost_than_limited(problem, x0, V):
    # wide limits: with |u| <= 20 this short problem's optimum is the bound itself after one pass
    lim = ILQR(problem, u_min=-500, u_max=500)
    unl = ILQR(problem, mode="unlimited", max_iterations=8, u_min=-500, u_max=500)
    U1, i1 = lim.improve(x0, V.copy())
    U2, i2 = unl.improve(x0, V.copy())
    assert i1.iterations == 1 and i2.iterations > 1
    assert i2.J < i1.J
    assert unl.name == "ilqr-unlimited"
