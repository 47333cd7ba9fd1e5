"""Baselines (SAC, steepest descent, conjugate gradient, box iLQR) on a short cart-pole problem."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.control.baselines.gradient import ConjugateGradient, GradientDescent
from nvc_pin.control.baselines.ilqr import ILQR
from nvc_pin.control.baselines.riccati import box_qp
from nvc_pin.control.baselines.sac import SAC
from nvc_pin.control.registry import controller_names, make_controller
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state

U_MAX = 20.0


@pytest.fixture(scope="module")
def problem():
    return cartpole_problem(CartPoleParams.paper(horizon=0.3))  # N = 60, Table II cost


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
    assert info.accepted and info.mig == pytest.approx(mig.min()) and mig.min() < 0
    changed = np.flatnonzero(np.any(U != V, axis=1))
    assert changed.size and np.all(U[changed] == U2[int(np.argmin(mig))])  # one constant action
    # the opposite action has MIG >= 0 everywhere: SAC must not act
    flipped = SAC(problem, u_min=-U_MAX, u_max=U_MAX, nominal="plan")
    flipped.optimal_action = lambda p, V_, J: V_ - (sac.optimal_action(p, V_, J) - V_)
    U, info = flipped.improve(x0, V.copy())
    assert not info.accepted and info.mig >= 0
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


# ------------------------------------------------ compiled iLQR passes (nvc_pin/backends/native/ilqr_passes.cpp)
from nvc_pin.model.manifold import StateManifold  # noqa: E402
from nvc_pin.ocp.cost import QuadraticCost  # noqa: E402
from nvc_pin.ocp.problem import ControlProblem  # noqa: E402
from tests.conftest import load_robot, require_native  # noqa: E402


@pytest.fixture(scope="module")
def ilqr_native():
    """The compiled iLQR passes (the test is skipped without them)."""
    return require_native("ilqr_passes")


def _random_ilqr_problem(name: str, seed: int, N: int = 30, R_u: float | None = None):
    """A random problem on ``name``: random diagonal weights, goal, start and plan; limits that bind."""
    robot = load_robot(name)
    rng = np.random.default_rng(seed)
    S = StateManifold(robot)
    n, nu = robot.ndx, robot.nu
    cost = QuadraticCost(robot, Q=rng.uniform(0.5, 5.0, n), x_goal=S.random_state(rng, 0.2),
                         P=rng.uniform(0.0, 2.0, n), R_u=None if R_u is None else R_u * np.ones(nu))
    problem = ControlProblem(robot, cost, N * 0.005, 0.005)
    x0 = S.random_state(rng, 0.3)
    U = rng.normal(size=(N, nu))
    lim = 0.4 + 0.6 * rng.uniform(size=nu)  # |u| <= ~1: many steps of the box QP clamp
    return problem, x0, np.clip(U, -lim, lim), -lim, lim


def _assert_passes_agree(a, b, rtol):
    for name in ("k", "K", "Vx", "Vxx", "Qu"):
        x, y = getattr(a, name), getattr(b, name)
        scale = max(1.0, float(np.abs(y).max()))
        assert np.abs(x - y).max() <= rtol * scale, (name, np.abs(x - y).max(), scale)
    for x, y in zip(a.dV, b.dV, strict=True):
        assert x == pytest.approx(y, rel=rtol, abs=rtol)


@pytest.mark.parametrize("name", ["cartpole", "double_pendulum", "ur5", "solo12"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_native_ilqr_backward_pass_equals_python(ilqr_native, name, seed):
    problem, x0, U, lo, hi = _random_ilqr_problem(name, seed, R_u=0.01 if seed == 2 else None)
    fast = ILQR(problem, u_min=lo, u_max=hi)
    slow = ILQR(problem, u_min=lo, u_max=hi, backend="python")
    general = ILQR(problem, u_min=lo, u_max=hi, backend="python")
    general.fast_single_input = False
    assert fast.uses_native and not slow.uses_native
    J, X, Fx, Fu, lx, lxx = fast.linearize(x0, U)
    clamped = interior = 0
    for mu, second_order in [(1e-3, True), (1.0, True), (10.0, False)]:
        a = fast.backward_pass(U, Fx, Fu, lx, lxx, mu, second_order)
        b = slow.backward_pass(U, Fx, Fu, lx, lxx, mu, second_order)
        assert a is not None and b is not None
        _assert_passes_agree(a, b, 1e-11)
        if problem.robot.nu == 1:  # the scalar Python path against the general (box-QP) one
            _assert_passes_agree(a, general.backward_pass(U, Fx, Fu, lx, lxx, mu, second_order), 1e-10)
        # the feedforward stays in the box; some inputs are clamped, some free (both branches run)
        V = U + a.k
        assert np.all(V >= lo - 1e-12) and np.all(V <= hi + 1e-12)
        at_bound = np.isclose(V, lo, rtol=0, atol=1e-12) | np.isclose(V, hi, rtol=0, atol=1e-12)
        clamped += int(at_bound.sum())
        interior += int((~at_bound).sum())
    assert clamped and interior
    # Q_uu + mu I indefinite: both paths refuse (None), not a wrong step
    assert fast.backward_pass(U, Fx, Fu, lx, lxx, -1e9) is None
    assert slow.backward_pass(U, Fx, Fu, lx, lxx, -1e9) is None


def test_native_box_qp_multi_input_matches_python(ilqr_native):
    """The compiled box QP on a one-step problem with several inputs and a dense, ill-conditioned
    Q_uu: feedforward, free set (gains zero on clamped rows) as :func:`box_qp`."""
    rng = np.random.default_rng(11)
    problem, x0, U, lo, hi = _random_ilqr_problem("ur5", 4, N=1)
    fast = ILQR(problem, u_min=lo, u_max=hi)
    slow = ILQR(problem, u_min=lo, u_max=hi, backend="python")
    assert fast.uses_native and not slow.uses_native
    n, nu = problem.robot.ndx, problem.robot.nu
    clamped_seen = free_seen = 0
    for _trial in range(20):
        Fx = np.eye(n)[None] + 0.1 * rng.normal(size=(1, n, n))
        Fu = rng.normal(size=(1, n, nu)) * np.logspace(-2, 1, nu)
        lx = 3.0 * rng.normal(size=(2, n))
        A = rng.normal(size=(2, n, n))
        lxx = A @ A.transpose(0, 2, 1)
        a = fast.backward_pass(U, Fx, Fu, lx, lxx, 1e-3)
        b = slow.backward_pass(U, Fx, Fu, lx, lxx, 1e-3)
        _assert_passes_agree(a, b, 1e-11)
        Hreg = Fu[0].T @ lxx[1] @ Fu[0] + 1e-3 * np.eye(nu)
        du, free = box_qp(Hreg, b.Qu[0], lo - U[0], hi - U[0])
        np.testing.assert_allclose(a.k[0], du, rtol=0, atol=1e-11 * max(1.0, np.abs(du).max()))
        assert not np.any(a.K[0][~free]) and np.all(np.any(a.K[0][free] != 0, axis=1))
        clamped_seen += int((~free).any())
        free_seen += int(free.any())
    assert clamped_seen and free_seen


@pytest.mark.parametrize("name", ["cartpole", "ur5", "solo12"])
def test_native_ilqr_forward_pass_equals_python(ilqr_native, name):
    problem, x0, U, lo, hi = _random_ilqr_problem(name, 5)
    fast = ILQR(problem, u_min=lo, u_max=hi)
    slow = ILQR(problem, u_min=lo, u_max=hi, backend="python")
    assert fast._native_forward and not slow._native_forward
    J, X, Fx, Fu, lx, lxx = fast.linearize(x0, U)
    bp = slow.backward_pass(U, Fx, Fu, lx, lxx, 1e-2)
    # a few ulp on the cart-pole: its one-input feedback product K dx rounds as numpy's unless numpy's
    # kernel fuses multiply-adds (measured 5.6e-17 on 4 of 30 steps on an AVX2/FMA machine, 0 without);
    # elsewhere the products sum in another order than numpy's, and solo12's falling free-flyer
    # amplifies those 1-ulp differences to ~1e-12 over 30 steps
    tol = 4 * np.finfo(float).eps if name == "cartpole" else 1e-11
    for alpha in (1.0, 0.25):
        Ua, Ja = fast.forward_pass(x0, U, X, bp, alpha)
        Ub, Jb = slow.forward_pass(x0, U, X, bp, alpha)
        assert np.abs(Ua - Ub).max() <= tol * max(1.0, np.abs(Ub).max())
        assert Ja == pytest.approx(Jb, rel=max(tol, 1e-14), abs=0)
        # the states are those of the plant (pure-Python step) under the returned controls
        assert Ja == pytest.approx(problem.cost(x0, Ua), rel=1e-13)
        assert np.all(Ua >= lo) and np.all(Ua <= hi)
    # alpha = 0 from the linearization's own trajectory: dx = 0, so u = U and J = J(U)
    U0, J0 = fast.forward_pass(x0, U, X, bp, 0.0)
    np.testing.assert_array_equal(U0, U)
    assert J0 == pytest.approx(J, rel=1e-13)


def test_native_ilqr_closed_loop_follows_python(ilqr_native, problem, x0):
    """Ten receding-horizon steps (N = 60): both paths take the same decisions and plans to rounding."""
    fast = ILQR(problem, mode="unlimited", max_iterations=4, u_min=-U_MAX, u_max=U_MAX)
    slow = ILQR(problem, mode="unlimited", max_iterations=4, u_min=-U_MAX, u_max=U_MAX, backend="python")
    assert fast.uses_native and fast._native_forward and not slow.uses_native
    xa = x0.copy()
    for _ in range(10):
        ua, _ = fast(0.0, xa), slow(0.0, xa)
        ia, ib = fast.last_info, slow.last_info
        assert (ia.accepted, ia.iterations, ia.backtracks, ia.status) == (ib.accepted, ib.iterations, ib.backtracks, ib.status)
        assert ia.J == pytest.approx(ib.J, rel=1e-10)
        np.testing.assert_allclose(fast.plan, slow.plan, rtol=0, atol=1e-9 * U_MAX)
        assert fast.mu == slow.mu
        xa = problem.discretization.step(xa, ua)


def test_native_ilqr_passes_reject_bad_shapes(ilqr_native, problem, x0, V):
    ilqr = ILQR(problem, u_min=-U_MAX, u_max=U_MAX)
    J, X, Fx, Fu, lx, lxx = ilqr.linearize(x0, V)
    N, n = problem.N, Fx.shape[1]
    out = [np.empty((N, 1)), np.empty((N, n)), np.empty((N + 1, n)), np.empty(((N + 1) * n, n)), np.empty((N, 1))]
    with pytest.raises(ValueError, match="Fx"):
        ilqr_native.backward(Fx[:-1].reshape(-1, n), Fu.reshape(-1, 1), lx, lxx.reshape(-1, n), np.zeros((N, 1)),
                             np.zeros((1, 1)), -U_MAX - V, U_MAX - V, 1e-3, True, *out)
    bp = ilqr.backward_pass(V, Fx, Fu, lx, lxx, 1e-3)
    d = problem.discretization
    with pytest.raises(ValueError, match="X and Xn"):
        ilqr_native.forward(d.model, d.data, d.B, d.dt, x0, V, X[:-1].copy(), bp.k, bp.K.reshape(N, n), 1.0,
                            ilqr.u_min, ilqr.u_max, np.empty((N, 1)), np.empty_like(X), x0, np.eye(n), np.zeros((1, 1)),
                            np.inf)
    with pytest.raises(ValueError, match="Q must be"):
        ilqr_native.forward(d.model, d.data, d.B, d.dt, x0, V, X, bp.k, bp.K.reshape(N, n), 1.0,
                            ilqr.u_min, ilqr.u_max, np.empty((N, 1)), np.empty_like(X), x0, np.eye(n - 1),
                            np.zeros((1, 1)), np.inf)


def test_ilqr_falls_back_to_python_without_native(problem, x0, V):
    slow = ILQR(problem, u_min=-U_MAX, u_max=U_MAX, backend="python")
    assert not slow.uses_native and not slow._native_forward
    U, info = slow.improve(x0, V.copy())
    assert info.accepted and info.J == pytest.approx(problem.cost(x0, U), rel=1e-12)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_ilqr_backward_pass_rejects_bad_shapes(problem, x0, V, backend):
    from nvc_pin.exceptions import ShapeError

    if backend == "compiled":
        require_native("ilqr_passes")
    ilqr = ILQR(problem, u_min=-U_MAX, u_max=U_MAX, backend=backend)
    assert ilqr.uses_native is (backend == "compiled")
    J, X, Fx, Fu, lx, lxx = ilqr.linearize(x0, V)
    with pytest.raises(ShapeError, match="Fx has shape"):
        ilqr.backward_pass(V, Fx[:-1], Fu, lx, lxx, 1e-3)
    with pytest.raises(ShapeError, match="lxx has shape"):
        ilqr.backward_pass(V, Fx, Fu, lx, lxx[:, :2], 1e-3)
    with pytest.raises(ShapeError, match="U has shape"):
        ilqr.backward_pass(np.hstack([V, V]), Fx, Fu, lx, lxx, 1e-3)


@pytest.mark.parametrize("name", ["cartpole", "ur5"])
def test_native_forward_pass_early_rejection_keeps_decisions(ilqr_native, name):
    """With ``J_reject`` the compiled pass may stop a candidate whose partial running cost already
    exceeds it; a candidate below ``J_reject`` completes with the very same controls and cost."""
    problem, x0, U, lo, hi = _random_ilqr_problem(name, 6, R_u=0.05)
    fast = ILQR(problem, u_min=lo, u_max=hi)
    assert fast._early_reject
    J, X, Fx, Fu, lx, lxx = fast.linearize(x0, U)
    bp = fast.backward_pass(U, Fx, Fu, lx, lxx, 1e-2)
    for alpha in (1.0, 0.5, 0.125):
        Ua, Ja = fast.forward_pass(x0, U, X, bp, alpha)
        assert np.isfinite(Ja)
        Ub, Jb = fast.forward_pass(x0, U, X, bp, alpha, J_reject=Ja * (1 + 1e-6))  # above: completes
        np.testing.assert_array_equal(Ub, Ua)
        assert Jb == Ja
        run = problem.dt * float(problem.cost_model.running(problem.rollout(x0, Ua)[:-1], Ua).sum())
        Uc, Jc = fast.forward_pass(x0, U, X, bp, alpha, J_reject=0.5 * run)  # below its running cost: rejected
        assert Jc == float("inf")
        stopped = np.flatnonzero(np.isnan(Uc[:, 0]))
        assert stopped.size and stopped[0] > 0  # the controls before the stop are those of the full pass
        np.testing.assert_array_equal(Uc[: stopped[0]], Ua[: stopped[0]])
    # an indefinite weight would allow negative running terms: no early rejection then
    cost = problem.cost_model
    Q_bad = cost.Q.copy()
    slow = ILQR(problem, u_min=lo, u_max=hi)
    cost.Q = Q_bad.copy()
    cost.Q[0, 0] = -1.0  # (bypassing the constructor's check) one negative weight
    try:
        assert not ILQR(problem, u_min=lo, u_max=hi)._early_reject
    finally:
        cost.Q = Q_bad
    assert slow._early_reject
