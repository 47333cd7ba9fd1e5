"""The compiled Euler sweeps (nvc_pin.backends.native) compute what the pure-Python path does: the
states bit for bit, the Jacobians and costates to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.dynamics.discretization import SemiImplicitEuler
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from tests.conftest import ROBOT_NAMES, load_robot, require_native


@pytest.fixture(scope="module")
def native_module():
    """The compiled Euler sweeps (the test is skipped without them)."""
    return require_native("euler_sweeps")


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_native_equals_python_bitwise(native_module, name):
    robot = load_robot(name)
    rng = np.random.default_rng(7)
    S = StateManifold(robot)
    fast = SemiImplicitEuler(robot, 0.005, backend="compiled")
    slow = SemiImplicitEuler(robot, 0.005, backend="python")
    assert fast.uses_native and not slow.uses_native
    x0 = S.random_state(rng, 0.3)
    U = 0.1 * rng.normal(size=(25, robot.nu))
    assert np.array_equal(fast.rollout(x0, U), slow.rollout(x0, U))
    a, b = fast.rollout_jacobians(x0, U), slow.rollout_jacobians(x0, U)
    assert np.array_equal(a[0], b[0])  # states bit for bit
    for x, y in zip(a[1:], b[1:]):  # Jacobians to rounding (matrix products may sum in another order)
        assert np.abs(x - y).max() <= 1e-14 * max(1.0, np.abs(y).max())
    # the plant step (pure Python) reproduces the native rollout bit for bit: the shift memo relies on it
    x = x0
    X = fast.rollout(x0, U)
    for k in range(U.shape[0]):
        x = fast.step(x, U[k])
        assert np.array_equal(x, X[k + 1])


def test_shift_memo_gives_the_full_sweep():
    robot = load_robot("cartpole")
    rng = np.random.default_rng(3)
    d = SemiImplicitEuler(robot, 0.005)
    x0 = StateManifold(robot).random_state(rng, 0.3)
    U = rng.normal(size=(30, 1))
    X = d.rollout_jacobians(x0, U)[0].copy()
    U2 = np.vstack([U[1:], U[-1:]])
    hits = d.memo_hits
    X2, Fx2, Fu2 = (a.copy() for a in d.rollout_jacobians(X[1], U2))
    assert d.memo_hits == hits + 1
    ref = SemiImplicitEuler(robot, 0.005)
    X3, Fx3, Fu3 = ref.rollout_jacobians(X[1].copy(), U2)
    assert np.array_equal(X2, X3) and np.array_equal(Fx2, Fx3) and np.array_equal(Fu2, Fu3)
    # the same sweep again (the next iteration from an accepted candidate) is reused whole
    X4, Fx4, Fu4 = (a.copy() for a in d.rollout_jacobians(X[1].copy(), U2.copy()))
    assert d.memo_hits == hits + 2
    assert np.array_equal(X4, X3) and np.array_equal(Fx4, Fx3) and np.array_equal(Fu4, Fu3)
    U2[3] += 1e-12  # any change of the controls is a new sweep
    d.rollout_jacobians(X[1].copy(), U2)
    assert d.memo_hits == hits + 2


def test_memo_remembers_the_default_plan_and_the_candidate():
    """Two slots: after sweeping a default plan V and a candidate C, the next step's sweep finds
    either one shifted (the candidate when it was accepted, V after a step without decrease), and
    a third plan evicts the older slot. Every reuse equals a fresh full sweep."""
    robot = load_robot("cartpole")
    rng = np.random.default_rng(5)
    x0 = StateManifold(robot).random_state(rng, 0.3)
    V, C, E = (rng.normal(size=(30, 1)) for _ in range(3))
    for kept in (V, C):
        d = SemiImplicitEuler(robot, 0.005)
        XV = d.rollout_jacobians(x0, V)[0].copy()
        XC = d.rollout_jacobians(x0, C)[0].copy()
        Xk = XV if kept is V else XC
        shifted = np.vstack([kept[1:], kept[-1:]])
        hits = d.memo_hits
        got = [a.copy() for a in d.rollout_jacobians(Xk[1].copy(), shifted)]
        assert d.memo_hits == hits + 1
        ref = [a.copy() for a in SemiImplicitEuler(robot, 0.005).rollout_jacobians(Xk[1].copy(), shifted)]
        assert all(np.array_equal(a, b) for a, b in zip(got, ref))
    # slots hold (shifted kept, the other); a new plan evicts the older one
    other = C if kept is V else V
    d.rollout_jacobians(x0, E)
    hits = d.memo_hits
    d.rollout_jacobians(x0, other)  # evicted: a full sweep, no hit
    assert d.memo_hits == hits
    d.rollout_jacobians(x0, E)  # still remembered
    assert d.memo_hits == hits + 1


def test_forget_makes_the_next_sweep_a_full_one():
    robot = load_robot("cartpole")
    rng = np.random.default_rng(8)
    d = SemiImplicitEuler(robot, 0.005)
    x0, U = StateManifold(robot).random_state(rng, 0.3), rng.normal(size=(30, 1))
    ref = [a.copy() for a in d.rollout_jacobians(x0, U)]
    d.forget()
    hits = d.memo_hits
    again = d.rollout_jacobians(x0, U)
    assert d.memo_hits == hits  # recomputed, not reused
    assert all(np.array_equal(a, b) for a, b in zip(ref, again))


def test_native_costates_equal_banded_solve(native_module):
    from nvc_pin.ocp.problem import CostateRecursion

    rng = np.random.default_rng(5)
    N, n = 50, 4
    Fx = np.eye(n) + 0.05 * rng.normal(size=(N, n, n))
    G = rng.normal(size=(N + 1, n))
    a = CostateRecursion(N, n, native_module).solve(Fx, G).copy()
    b = CostateRecursion(N, n, None).solve(Fx, G).copy()
    ref = np.zeros((N + 1, n))
    ref[N] = G[N]
    for k in range(N - 1, -1, -1):
        ref[k] = Fx[k].T @ ref[k + 1] + G[k]
    assert np.abs(a - ref).max() <= 1e-13 * np.abs(ref).max()
    assert np.abs(b - ref).max() <= 1e-13 * np.abs(ref).max()


@pytest.mark.parametrize("name", ROBOT_NAMES)
@pytest.mark.parametrize("full_Q", [False, True])
def test_native_cost_equals_numpy_cost(native_module, name, full_Q):
    """J and its tangent gradient from the compiled pass equal the numpy formulas (flat
    models: the same atan2 errors; floating bases: pinocchio::difference / dDifference)."""
    from nvc_pin.ocp.cost import QuadraticCost

    robot = load_robot(name)
    rng = np.random.default_rng(11)
    S = StateManifold(robot)
    n = robot.ndx
    A = rng.normal(size=(n, n))
    Q = A @ A.T if full_Q else rng.uniform(0.5, 3.0, n)
    X = np.array([S.random_state(rng, 0.5) for _ in range(21)])
    U = rng.normal(size=(20, robot.nu))
    fast = QuadraticCost(robot, Q, x_goal=S.random_state(rng, 0.5), P=2.0, R_u=0.3)
    slow = QuadraticCost(robot, Q, x_goal=fast.x_goal, P=2.0, R_u=0.3)
    slow._native = None
    assert fast.checks_finite_states(X) and not slow.checks_finite_states(X)  # compiled against numpy
    J1, G1, Gu1 = fast.total_and_gradients(X, U, 0.01)
    J2, G2, Gu2 = slow.total_and_gradients(X, U, 0.01)
    assert abs(J1 - J2) <= 1e-13 * abs(J2)
    assert abs(fast.total(X, U, 0.01) - J2) <= 1e-13 * abs(J2)
    assert np.abs(G1 - G2).max() <= 1e-13 * np.abs(G2).max()
    assert np.array_equal(Gu1, Gu2)
    X_bad = X.copy()
    X_bad[5, robot.nq] = np.nan
    assert fast.total(X_bad, U, 0.01) == np.inf  # a non-finite trajectory costs +inf


def test_native_costates_gradient_equals_loop(native_module):
    rng = np.random.default_rng(6)
    N, n, nu = 40, 6, 2
    Fx = np.eye(n) + 0.05 * rng.normal(size=(N, n, n))
    Fu = rng.normal(size=(N, n, nu))
    G = rng.normal(size=(N + 1, n))
    rho, grad = np.zeros((N + 1, n)), np.zeros((N, nu))
    native_module.costates_gradient(Fx.reshape(N * n, n), Fu.reshape(N * n, nu), G, rho, grad)
    ref = np.zeros((N + 1, n))
    ref[N] = G[N]
    for k in range(N - 1, -1, -1):
        ref[k] = Fx[k].T @ ref[k + 1] + G[k]
    assert np.abs(rho - ref).max() <= 1e-13 * np.abs(ref).max()
    g_ref = np.einsum("kij,ki->kj", Fu, ref[1:])
    assert np.abs(grad - g_ref).max() <= 1e-13 * np.abs(g_ref).max()
    with pytest.raises(ValueError, match="shapes"):
        native_module.costates_gradient(Fx.reshape(N * n, n), Fu.reshape(N * n, nu), G, rho[:-1], grad)


def test_native_adjoint_update_rejects_inconsistent_arguments(native_module):
    robot = load_robot("cartpole")
    rng = np.random.default_rng(7)
    cost = QuadraticCost(robot, Q=1.0, P=1.0)
    args = cost.native_state_cost_args()
    N, n, nu = 20, robot.ndx, robot.nu
    d = SemiImplicitEuler(robot, 0.01)
    U = rng.normal(size=(N, nu))
    X, Fx, Fu = d.rollout_jacobians(StateManifold(robot).random_state(rng, 0.1), U)
    G, rho, p, W = np.zeros((N + 1, n)), np.zeros((N + 1, n)), np.zeros((N, nu)), np.zeros((N, nu))
    lim = np.ones(nu)

    def call(**kw):
        a = dict(model=robot.model, X=X, Fx=Fx.reshape(-1, n), Fu=Fu.reshape(-1, nu), cost=args, dt=0.01, G=G,
                 rho=rho, p=p, R_inv=np.eye(nu), gamma=0.1, U=U, lo=-lim, hi=lim, W=W)
        a.update(kw)
        return native_module.adjoint_update(*a.values())

    J, predicted = call()
    assert np.isfinite(J) and predicted >= 0.0  # a descent direction, clipped: no increase to first order
    with pytest.raises(ValueError, match="adjoint_update"):
        call(p=np.zeros((N - 1, nu)))
    with pytest.raises(ValueError, match="adjoint_update"):
        call(R_inv=np.eye(nu + 1))
    with pytest.raises(ValueError, match="cost must be"):
        call(cost=args[:-1])
