"""``QuadraticCost(..., u_ref=...)``: the control term ``1/2 (u - u_ref)^T R_u (u - u_ref)`` in the
numpy and the compiled cost, its gradient against central finite differences, the two twins of NVC's
update on it, and the typed errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_native, twin_plan_tolerance

from nvc_pin.control import NVC, NVCSettings
from nvc_pin.exceptions import InvalidParameter, ShapeError
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.plants import ModelPlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state

U_REF = np.array([3.0])


def _with_reference(problem: ControlProblem, u_ref, backend: str = "auto") -> ControlProblem:
    c = problem.cost_model
    cost = QuadraticCost(problem.robot, c.Q, c.x_goal, P=c.P, R_u=c.R_u, u_ref=u_ref, backend=backend)
    return ControlProblem(problem.robot, cost, problem.horizon, problem.dt, discretization=problem.discretization)


@pytest.fixture(scope="module")
def cartpole():
    return cartpole_problem(CartPoleParams(generated=False))


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_the_control_term_is_measured_from_the_reference(cartpole, backend):
    if backend == "compiled":
        require_native("euler_sweeps")
    problem = _with_reference(cartpole, U_REF, backend)
    cost, plain = problem.cost_model, cartpole.cost_model
    rng = np.random.default_rng(0)
    U = rng.uniform(-5, 5, (problem.N, 1))
    X = problem.rollout(initial_state(problem.robot, 2.0), U)
    dt = problem.dt
    extra = 0.5 * dt * float(np.sum(((U - U_REF) @ cost.R_u) * (U - U_REF))) - \
        0.5 * dt * float(np.sum((U @ cost.R_u) * U))
    assert cost.total(X, U, dt) == pytest.approx(plain.total(X, U, dt) + extra, rel=1e-12)
    J, _, Gu = cost.total_and_gradients(X, U, dt)
    assert J == pytest.approx(cost.total(X, U, dt), rel=1e-12)
    np.testing.assert_allclose(Gu, dt * (U - U_REF) @ cost.R_u, rtol=1e-12)
    per_step = 0.5 * np.einsum("ki,ij,kj->k", U - U_REF, cost.R_u, U - U_REF) - \
        0.5 * np.einsum("ki,ij,kj->k", U, cost.R_u, U)
    scale = np.abs(plain.running(X[:-1], U)).max()  # the difference of two such numbers rounds at eps * scale
    np.testing.assert_allclose(cost.running(X[:-1], U) - plain.running(X[:-1], U), per_step, rtol=1e-10,
                               atol=1e-13 * scale)
    assert dt * per_step.sum() == pytest.approx(extra, rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_its_gradient_is_the_finite_difference(cartpole, seed):
    """dJ/dU of the problem with a reference (the adjoint and the control term) against central
    differences of J at random plans and states."""
    problem = _with_reference(cartpole, U_REF)
    rng = np.random.default_rng(seed)
    x0 = initial_state(problem.robot, rng.uniform(-3, 3))
    U = rng.uniform(-10, 10, (problem.N, 1))
    _, grad = problem.value_and_gradient(x0, U)
    h = 1e-6
    for k in rng.choice(problem.N, 6, replace=False):
        Up, Um = U.copy(), U.copy()
        Up[k, 0] += h
        Um[k, 0] -= h
        fd = (problem.cost(x0, Up) - problem.cost(x0, Um)) / (2 * h)
        assert grad[k, 0] == pytest.approx(fd, rel=1e-5, abs=1e-7 * max(1.0, abs(fd)))


def test_the_compiled_twin_charges_the_reference():
    """NVC's compiled update on a cost with u_ref takes the Python loop's decisions and plans over a
    closed loop from hanging (re-synchronised every step), and differs from the run without it."""
    require_native("euler_sweeps", "codegen", "ilqr_passes")
    problem = _with_reference(cartpole_problem(CartPoleParams()), U_REF)
    limits = dict(u_min=-20.0, u_max=20.0)
    fast = NVC(problem, NVCSettings.robust(), **limits)
    slow = NVC(problem, NVCSettings.robust(), backend="python", **limits)
    assert (fast.backend, slow.backend) == ("compiled", "python")
    plant = ModelPlant(problem.robot, problem.dt, "rk4", 5)
    x = initial_state(problem.robot, np.pi)
    for i in range(60):
        uf = fast(i * fast.dt, x)
        slow(i * slow.dt, x)
        a, b = fast.last_info, slow.last_info
        assert a.compiled
        assert (a.iterations, a.backtracks, a.status, a.accepted) == (b.iterations, b.backtracks, b.status, b.accepted)
        assert a.J == pytest.approx(b.J, rel=1e-9, abs=1e-12)
        assert np.max(np.abs(fast.plan - slow.plan)) <= twin_plan_tolerance(slow, x)
        slow.plan, slow.feedback.Xbar, slow.feedback.K[:] = fast.plan.copy(), fast.feedback.Xbar.copy(), fast.feedback.K
        x = plant.step(x, uf)
    # the same start without the reference: the costs differ, so the reference reached the kernel
    plain = NVC(cartpole_problem(CartPoleParams()), NVCSettings.robust(), **limits)
    x = initial_state(problem.robot, np.pi)
    plain(0.0, x)
    fast.reset()
    fast(0.0, x)
    plain(plain.dt, x)
    fast(fast.dt, x)
    assert fast.last_info.compiled and plain.last_info.compiled
    assert fast.last_info.J_default != pytest.approx(plain.last_info.J_default, rel=1e-6)


def test_bad_references_are_typed_errors(cartpole):
    c = cartpole.cost_model
    with pytest.raises(InvalidParameter, match=r"u_ref.*with a control cost R_u"):
        QuadraticCost(cartpole.robot, c.Q, c.x_goal, u_ref=[1.0])
    with pytest.raises(ShapeError, match="u_ref"):
        QuadraticCost(cartpole.robot, c.Q, c.x_goal, R_u=0.2, u_ref=[1.0, 2.0])
    with pytest.raises(Exception, match="u_ref"):
        QuadraticCost(cartpole.robot, c.Q, c.x_goal, R_u=0.2, u_ref=[np.nan])
    assert QuadraticCost(cartpole.robot, c.Q, c.x_goal, R_u=0.2, u_ref=[0.0]).u_ref is None  # zero: no reference
