"""NVC: eq. (8), descent under scaling (Propositions 1, 2), saturations, the box QP,
variant (15) with (16) against steepest descent (14) (Propositions 3, 4), Algorithm I,
and the cart-pole inversion in closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.control import NVC
from nvc_pin.control.box_qp import BoxQP
from nvc_pin.control.saturation import SATURATIONS
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.cost_base import Cost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state, inversion_outcome
from tests.conftest import load_robot, require_native


def make(name, seed, N=40, dt=0.01, u_lim=None):
    robot = load_robot(name)
    rng = np.random.default_rng(seed)
    S = StateManifold(robot)
    cost = QuadraticCost(robot, Q=rng.uniform(1.0, 5.0, robot.ndx), x_goal=S.random_state(rng, 0.0), P=1.0)
    problem = ControlProblem(robot, cost, N * dt, dt)
    x0 = S.random_state(rng, 0.1)
    lim = u_lim if u_lim is not None else 2.0
    V = rng.uniform(-0.5 * lim, 0.5 * lim, size=(problem.N, robot.nu))
    return problem, x0, V, rng, lim


@pytest.mark.parametrize("name", ["cartpole", "double_pendulum", "ur5"])
def test_eq8_matches_explicit_inverse(name):
    problem, x0, V, rng, lim = make(name, 0)
    R = np.diag(rng.uniform(0.1, 1.0, problem.robot.nu))
    ctl = NVC(problem, R=R, gamma=0.2)
    sol = problem.evaluate_adjoint(x0, V)
    w = ctl.direction(sol, V)
    a = -0.2 * sol.J
    for k in range(problem.N):
        p = sol.p[k]
        # the defining equation (Lambda + R) w = alpha_d p, to rounding of its terms
        residual = (np.outer(p, p) + R) @ w[k] - a * p
        assert np.abs(residual).max() < 1e-12 * abs(a) * max(1.0, np.abs(p).max())


@pytest.mark.parametrize("name", ["cartpole", "double_pendulum", "ur5"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_any_positive_diagonal_scaling_is_descent(name, seed):
    """Proposition 2: w_s = Gamma(t) w keeps dJ < 0, to first order and for a small step."""
    problem, x0, V, rng, _ = make(name, seed)
    ctl = NVC(problem, R=0.3, gamma=0.1)
    sol = problem.evaluate_adjoint(x0, V)
    w = ctl.direction(sol, V)
    Gamma = rng.uniform(0.01, 10.0, size=w.shape)
    ws = Gamma * w
    first_order = float(np.sum(sol.gradient * ws))
    assert first_order < 0
    eps = 1e-4 / max(1e-12, np.abs(ws).max())
    dJ = problem.cost(x0, V + eps * ws) - sol.J
    assert dJ < 0
    assert dJ == pytest.approx(eps * first_order, rel=1e-2)


@pytest.mark.parametrize("mode", sorted(SATURATIONS))
@pytest.mark.parametrize("name", ["cartpole", "double_pendulum"])
def test_each_saturation_keeps_limits_and_small_steps_reduce_cost(mode, name):
    problem, x0, V, rng, lim = make(name, 3)
    lo, hi = -lim * np.ones(problem.robot.nu), lim * np.ones(problem.robot.nu)
    ctl = NVC(problem, R=0.3, gamma=0.5)
    sol = problem.evaluate_adjoint(x0, V)
    w = ctl.direction(sol, V) * 1e3  # large enough that the limits bind
    sat = SATURATIONS[mode]
    U = sat(V, w, 1.0, lo, hi)
    assert np.all(U >= lo - 1e-12) and np.all(U <= hi + 1e-12)
    assert np.any(np.isclose(U, hi) | np.isclose(U, lo))
    # the saturated update is u - v = Gamma w with Gamma >= 0 componentwise
    d = U - V
    assert np.all(d * w >= -1e-12)
    assert float(np.sum(sol.gradient * d)) < 0
    s = 1e-5 / np.abs(w).max()
    assert problem.cost(x0, sat(V, w, s, lo, hi)) < sol.J


@pytest.mark.parametrize("name", ["cartpole", "ur5"])
def test_variant15_with_eq16_equals_steepest_descent(name):
    """Propositions 3 and 4: with R = I and alpha_d from (16), (15) equals (14) w = -R v - p."""
    problem, x0, V, rng, _ = make(name, 4)
    ctl = NVC(problem, R=1.0, gamma=0.1, variant="control", alpha="eq16")
    sol = problem.evaluate_adjoint(x0, V)
    w = ctl.direction(sol, V)
    steepest = -V - sol.p
    # equal to rounding: (15) forms alpha_d p with |alpha_d| ~ |p|^2, so its rounding
    # scale is eps * |alpha_d| |p| per step
    alpha = -(np.sum(sol.p * V, axis=1) + np.sum(sol.p**2, axis=1) + 1.0)
    scale = np.abs(alpha) * np.abs(sol.p).max(axis=1) + np.abs(steepest).max(axis=1)
    assert np.all(np.abs(w - steepest).max(axis=1) < 1e-13 * scale)
    assert not np.allclose(ctl.direction(sol, V + 1.0), steepest)  # the test can fail


def test_box_qp_equals_clipping_for_one_input():
    """With one input the per-step QP is a 1-D convex quadratic: its box solution is the
    clipped unconstrained minimiser, i.e. eq. (8) clipped."""
    problem, x0, V, rng, lim = make("cartpole", 5, u_lim=3.0)
    ctl = NVC(problem, R=0.2, gamma=0.5)
    sol = problem.evaluate_adjoint(x0, V)
    w = ctl.direction(sol, V)
    lo, hi = np.array([-lim]), np.array([lim])
    qp = BoxQP(problem.N, 1, ctl.R)
    wq = qp.solve(sol.p, np.full(problem.N, -0.5 * sol.J), V, lo, hi)
    assert np.any(np.abs(np.clip(V + w, lo, hi) - (V + w)) > 1e-6)  # limits bind somewhere
    assert np.allclose(V + wq, np.clip(V + w, lo, hi), atol=1e-7)


def _box_qp_2d_by_enumeration(p, alpha, R, lo, hi):
    """Exact minimiser of 1/2 (p^T w - alpha)^2 + 1/2 w^T R w on a 2-D box: enumerate the
    interior, the four edges (one bound active, the other coordinate in closed form) and the
    four vertices; the best feasible candidate. Compared in w, not in the objective (whose
    value is ill-conditioned when |p| is large)."""
    H = np.outer(p, p) + R
    b = alpha * p
    Rp = np.linalg.solve(R, p)
    cands = [alpha * Rp / (1.0 + p @ Rp)]  # interior: Sherman-Morrison, well conditioned
    for i in (0, 1):
        j = 1 - i
        for bound in (lo[i], hi[i]):
            w = np.zeros(2)
            w[i] = bound
            w[j] = (b[j] - H[j, i] * bound) / H[j, j]
            cands.append(w)
    cands += [np.array([a, c]) for a in (lo[0], hi[0]) for c in (lo[1], hi[1])]

    def f(w):
        return 0.5 * (p @ w - alpha) ** 2 + 0.5 * w @ R @ w

    feas = [w for w in cands if np.all(w >= lo - 1e-15) and np.all(w <= hi + 1e-15)]
    return min(feas, key=f)


def test_box_qp_is_exact_and_descends_with_two_inputs():
    problem, x0, V, rng, lim = make("double_pendulum", 6, u_lim=1.0)
    ctl = NVC(problem, R=[0.2, 0.5], gamma=0.5)
    sol = problem.evaluate_adjoint(x0, V)
    alpha = np.full(problem.N, -0.5 * sol.J)
    lo, hi = -0.2 * np.ones(2), 0.2 * np.ones(2)
    Vs = np.clip(V, lo, hi)
    wq = BoxQP(problem.N, 2, ctl.R).solve(sol.p, alpha, Vs, lo, hi)
    active = 0
    for k in range(problem.N):
        ref = _box_qp_2d_by_enumeration(sol.p[k], alpha[k], ctl.R, lo - Vs[k], hi - Vs[k])
        assert np.abs(wq[k] - ref).max() <= 1e-6 * max(1e-3, np.abs(ref).max())
        assert sol.p[k] @ wq[k] <= 0
        active += int(np.any(np.isclose(ref, lo - Vs[k]) | np.isclose(ref, hi - Vs[k])))
    assert active > 0  # some steps had a binding limit


@pytest.mark.parametrize("saturation", ["clip", "stretch", "scale", "qp"])
def test_algorithm1_decreases_cost_and_never_accepts_an_increase(saturation):
    problem, x0, V, rng, lim = make("double_pendulum", 7, u_lim=1.0)
    ctl = NVC(problem, R=0.2, gamma=0.3, u_min=-lim, u_max=lim, saturation=saturation)
    U, info = ctl.improve(x0, V.copy())
    assert info.accepted
    assert info.J < info.J_default
    assert info.J == pytest.approx(problem.cost(x0, U), rel=1e-12)
    assert np.all(np.abs(U) <= lim + 1e-12)
    # from a plan that is a local minimiser of nothing better to find: a far-too-strict dJ_min
    strict = NVC(problem, R=0.2, gamma=0.3, u_min=-lim, u_max=lim, saturation=saturation, dJ_min=1e12)
    U2, info2 = strict.improve(x0, V.copy())
    assert not info2.accepted and np.array_equal(U2, V)


def test_receding_horizon_shifts_the_plan():
    problem, x0, V, rng, lim = make("cartpole", 8)
    ctl = NVC(problem, R=0.2, gamma=0.1, U_init=V)
    ctl(0.0, x0)
    plan = ctl.plan.copy()
    ctl.improve = lambda x, V: (V, ctl.last_info)  # keep the default: only the shift remains
    ctl(problem.dt, x0)
    assert np.array_equal(ctl.plan[:-1], plan[1:])
    assert np.array_equal(ctl.plan[-1], plan[-1])


@pytest.mark.parametrize("u_max, duration", [(20.0, 6.0), (5.0, 10.0)])
def test_cartpole_inverts_from_hanging(u_max, duration, plant):
    """The cart-pole from theta0 = pi inverts (|theta| < 0.1, |thetadot| < 0.5, |x_c| < 0.5 over
    the last second) within the given time on each plant of ``tests/conftest.py``, and the force
    never exceeds the limit: Table II's setting on the controller's own model (the paper's
    experiment), the robust default on every other plant."""
    setting = CartPoleParams.paper if plant.name == "own-model" else CartPoleParams
    params = setting(u_max=u_max, duration=duration)
    ctl = cartpole_nvc(params)
    result = simulate(ctl, initial_state(ctl.problem.robot, np.pi), duration, plant=plant.make(ctl.problem))
    outcome = inversion_outcome(result)
    assert outcome["success"], outcome
    assert np.abs(result.controls).max() <= u_max + 1e-12
    assert np.abs(result.controls).max() > 0.9 * u_max  # the limit was needed


@pytest.mark.parametrize("grow_ratio", [0.0, 0.6, 0.95])
def test_step_memory_starts_where_documented(grow_ratio):
    """With ``step_memory`` each line search starts at the last accepted beta, or one step
    longer when that step achieved ``grow_ratio`` of its first-order predicted decrease."""
    ctl = cartpole_nvc(CartPoleParams.paper(), grow_ratio=grow_ratio)
    disc = ctl.problem.discretization
    x = initial_state(ctl.problem.robot, np.pi)
    beta_prev, ratio, checked, held = 0, 1.0, 0, 0
    for i in range(120):
        u = ctl(i * ctl.dt, x)
        info = ctl.last_info
        if info.beta0 is not None:
            grow = ratio >= grow_ratio
            want = max(0, beta_prev - 1) if grow else beta_prev
            assert info.beta0 == want
            checked += 1
            held += not grow
            if info.accepted:
                beta_prev, ratio = info.backtracks, info.decrease_ratio
                assert ratio > 0  # an accepted step decreased J along a descent direction
        x = disc.step(x, u)
    assert checked > 100
    assert (held == 0) == (grow_ratio == 0.0)


def test_grow_ratio_must_be_nonnegative():
    from nvc_pin.exceptions import InvalidParameter

    with pytest.raises(InvalidParameter, match="grow_ratio"):
        cartpole_nvc(CartPoleParams.paper(), grow_ratio=-0.5)


@pytest.mark.parametrize("nu", [2, 3])
@pytest.mark.parametrize("p_scale", [1.0, 1e6])
def test_face_enumeration_equals_the_sparse_qp(nu, p_scale):
    """The exact per-step enumeration and ProxQP's sparse lifted QP give the same update,
    also when |p| ~ 1e6 (the cart-pole's costates), and the update is a descent direction."""
    rng = np.random.default_rng(nu)
    N = 40
    A = rng.normal(size=(nu, nu))
    R = A @ A.T + 0.2 * np.eye(nu)
    p = rng.normal(size=(N, nu)) * p_scale
    alpha = -np.abs(rng.normal(size=N)) * 10.0
    lo, hi = -1.2 * np.ones(nu), 1.2 * np.ones(nu)
    V = rng.uniform(-1.0, 1.0, (N, nu))
    V[::2, 0] = hi[0]  # plans at a limit: that input can only move inward
    V[1::4, 1] = lo[1]
    qp = BoxQP(N, nu, R)
    we = qp.solve(p, alpha, V, lo, hi)
    wq = qp.solve(p, alpha, V, lo, hi, method="qp")
    # ProxQP stops at eps_abs = 1e-10 max|alpha| on the lifted residuals: agree to that
    assert np.abs(we - wq).max() <= 1e-6 * np.abs(wq).max() + 1e-10 * np.abs(alpha).max()
    f = qp.enumeration.objective
    assert np.all(f(p, alpha, we) <= f(p, alpha, wq) + 1e-13 * np.abs(f(p, alpha, wq)))  # never worse
    if nu == 2:  # against the closed-form enumeration of edges and vertices
        for k in range(N):
            ref = _box_qp_2d_by_enumeration(p[k], alpha[k], R, lo - V[k], hi - V[k])
            assert np.abs(we[k] - ref).max() <= 1e-9 * max(np.abs(ref).max(), 1e-12)
    assert np.all(V + we >= lo - 1e-15) and np.all(V + we <= hi + 1e-15)
    assert np.all(np.einsum("ki,ki->k", p, we) <= 1e-12 * np.abs(p).max() * np.abs(we).max())
    bound = np.isclose(V + we, lo) | np.isclose(V + we, hi)
    assert bound.any() and (~bound).any()  # both free and clamped inputs occur


def test_qp_saturation_closed_loop_inverts_the_cartpole():
    """The exact box update in the paper's closed loop (through ProxQP a 15 s run took over
    10 minutes and fell back to clipping near the goal; the enumeration never fails)."""
    ctl = cartpole_nvc(CartPoleParams.paper(), saturation="qp")
    x0 = initial_state(ctl.problem.robot, np.pi)
    res = simulate(ctl, x0, 4.5)
    assert inversion_outcome(res)["success"]
    assert res.status == "completed"


@pytest.mark.parametrize("name", ["cartpole", "double_pendulum", "ur5", "solo12"])
@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_update_equals_the_python_one(name, seed):
    """``ControlProblem.evaluate_nvc_update`` (one compiled pass: cost, costates, eq. (8), eq. (12))
    against ``evaluate_adjoint`` + ``NVC.direction`` + the clipped predicted decrease."""
    problem, x0, V, rng, lim = make(name, seed, dt=0.002 if name == "solo12" else 0.01)
    nu = problem.robot.nu
    R = np.diag(rng.uniform(0.1, 1.0, nu)) if nu > 1 else 0.3
    lo, hi = -lim * np.ones(nu), lim * np.ones(nu)
    ctl = NVC(problem, R=R, gamma=0.2, u_min=lo, u_max=hi)
    require_native("euler_sweeps")
    fast = problem.evaluate_nvc_update(x0, V, ctl.R_inv, 0.2, lo, hi)
    assert fast is not None  # the compiled update ran
    J, p, w, predicted = fast
    sol = problem.evaluate_adjoint(x0, V)
    w_ref = ctl.direction(sol, V)
    pred_ref = -problem.dt * float(np.einsum("ki,ki->", sol.p, np.clip(V + w_ref, lo, hi) - V))
    assert np.isfinite(sol.J)
    assert J == sol.J  # the same compiled state cost
    assert np.array_equal(p, sol.p)  # the same compiled costate pass, then / dt
    scale = np.abs(w_ref).max()
    assert scale > 0
    assert np.abs(w - w_ref).max() <= 1e-14 * scale  # summation order of p^T R^-1 p only
    assert abs(predicted - pred_ref) <= 1e-12 * abs(pred_ref)
    if nu == 1:
        assert np.array_equal(w, w_ref)


def _count_compiled_updates(monkeypatch, problem) -> list:
    """A one-element list counting the calls of ``problem.evaluate_nvc_update`` that ran the
    compiled update (those that did not return ``None``)."""
    count = [0]
    original = problem.evaluate_nvc_update

    def counting(*args, **kwargs):
        out = original(*args, **kwargs)
        count[0] += out is not None
        return out

    monkeypatch.setattr(problem, "evaluate_nvc_update", counting)
    return count


def test_compiled_update_gives_the_same_closed_loop(monkeypatch):
    """The cart-pole's NVC with the compiled update and with the Python one: the same plans
    (on Pinocchio's algorithms; the update by the generated step's vector-Jacobian products
    equals the Jacobian one to rounding, tests/test_generated.py)."""
    require_native("euler_sweeps")
    p = CartPoleParams.paper(generated=False)
    runs = []
    for fast in (True, False):
        ctl = cartpole_nvc(p, backend="compiled" if fast else "python")
        compiled = _count_compiled_updates(monkeypatch, ctl.problem)
        res = simulate(ctl, initial_state(ctl.problem.robot, np.pi), 0.5, progress=False)
        if fast:  # at least one compiled update per control step
            assert compiled[0] >= res.controls.shape[0] > 0
        else:
            assert compiled[0] == 0
        runs.append((res.controls.copy(), ctl.plan.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_compiled_update_reports_a_diverging_rollout():
    problem, x0, V, rng, lim = make("cartpole", 0)
    x0 = x0.copy()
    x0[-1] = 1e300  # the rollout overflows
    ctl = NVC(problem, R=0.3, gamma=0.2)
    require_native("euler_sweeps")
    fast = problem.evaluate_nvc_update(x0, V, ctl.R_inv, 0.2, ctl.u_min, ctl.u_max)
    assert fast is not None  # the compiled update ran
    assert fast[0] == float("inf")
    U, info = ctl.improve(x0, V)
    assert info.status == "nonfinite" and np.array_equal(U, V)


def test_a_cost_with_only_total_and_gradients_still_runs():
    """ControlProblem accepts any :class:`Cost` that defines only ``total`` and ``total_and_gradients``:
    NVC then takes the Python update (no compiled pass) and the line search checks finiteness itself."""
    problem, x0, V, rng, lim = make("double_pendulum", 0)
    inner = problem.cost_model

    class PlainCost(Cost):
        robot = inner.robot

        def total(self, X, U, dt):
            return inner.total(X, U, dt)

        def total_and_gradients(self, X, U, dt):
            return inner.total_and_gradients(X, U, dt)

    plain = ControlProblem(problem.robot, PlainCost(), problem.horizon, problem.dt)
    assert plain.evaluate_nvc_update(x0, V, np.eye(problem.robot.nu), 0.2, -lim, lim) is None
    ctl_plain, ctl = NVC(plain, R=0.3, gamma=0.2), NVC(problem, R=0.3, gamma=0.2)
    U1, info1 = ctl_plain.improve(x0, V.copy())
    U2, info2 = ctl.improve(x0, V.copy())
    assert info1.accepted and info1.J < info1.J_default
    assert info1.J == pytest.approx(info2.J, rel=1e-12) and np.allclose(U1, U2, rtol=0, atol=1e-9)
    x_bad = x0.copy()
    x_bad[-1] = 1e300
    assert plain.evaluate_cost(x_bad, V) == float("inf")
