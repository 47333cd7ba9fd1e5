"""Controller guarantees.

* The controller never returns a non-finite control or one outside its limits
  (hypothesis over random states and limits, on the cart-pole and on random robots).
* A non-finite rollout or gradient falls back to the default control (the shifted plan)
  and says so: ``last_info.status == "nonfinite"``.
* The line search never accepts an increase: ``last_info.J <= last_info.J_default``.
* ``simulate`` detects divergence (non-finite state, velocity beyond a bound) and returns
  a status instead of raising.
* Same input, same result: two runs give bitwise-identical states.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nvc_pin.control import NVC
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import AdjointSolution, ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.status import RunStatus
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, cartpole_robot

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_properties import load, trees  # noqa: E402 - the random URDF trees

STATUSES = {"ok", "converged", "no_decrease", "nonfinite"}
SATURATIONS = ["clip", "stretch", "scale", "qp"]

# the Table II cart-pole on a short horizon (20 steps of 10 ms) keeps the properties fast
SHORT = CartPoleParams(horizon=0.2, ts=0.01)


def _settings(n: int):
    return settings(
        max_examples=n, derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck)
    )


@pytest.fixture(scope="module")
def cartpole():
    return cartpole_problem(SHORT, cartpole_robot(20.0))


def _nvc(problem, **kw):
    p = SHORT.nvc
    base = dict(R=p.R, gamma=p.gamma, k=p.k, max_backtracks=p.max_backtracks)
    base.update(kw)
    return NVC(problem, **base)


def _check_update(ctl, u, lo, hi):
    """The control is finite, inside the box, and the plan kept never costs more than the default."""
    info = ctl.last_info
    assert u.shape == (ctl.problem.robot.nu,)
    assert np.all(np.isfinite(u)), (u, info)
    assert np.all(u >= lo) and np.all(u <= hi), (u, lo, hi)
    assert np.all(np.isfinite(ctl.plan)) and np.all(ctl.plan >= lo) and np.all(ctl.plan <= hi)
    assert info.status in STATUSES, info.status
    if info.status == "nonfinite":
        assert not info.accepted
    else:
        assert info.J <= info.J_default, info
        if info.accepted:
            assert info.J < info.J_default, info


# --------------------------------------------------------------------------- limits
limits = st.tuples(st.floats(-30.0, 10.0), st.floats(1e-3, 40.0)).map(lambda t: (t[0], t[0] + t[1]))
#: sometimes one side or both unbounded
limits = st.tuples(limits, st.sampled_from(["box", "box", "no_lower", "no_upper", "none"])).map(
    lambda t: (
        -np.inf if t[1] in ("no_lower", "none") else t[0][0],
        np.inf if t[1] in ("no_upper", "none") else t[0][1],
    )
)


@_settings(60)
@given(
    lim=limits,
    x_c=st.floats(-2.0, 2.0),
    theta=st.floats(-np.pi, np.pi),
    v=st.tuples(st.floats(-10.0, 10.0), st.floats(-20.0, 20.0)),
    saturation=st.sampled_from(SATURATIONS),
)
def test_cartpole_control_is_finite_and_within_limits(cartpole, lim, x_c, theta, v, saturation):
    lo, hi = np.array([lim[0]]), np.array([lim[1]])
    ctl = _nvc(cartpole, u_min=lo, u_max=hi, saturation=saturation)
    x = cartpole.robot.state({"slider": x_c, "hinge": theta}, {"slider": v[0], "hinge": v[1]})
    for i in range(3):
        u = ctl(i * ctl.dt, x)
        _check_update(ctl, u, lo, hi)
        x = cartpole.discretization.step(x, u)


@_settings(40)
@given(
    spec=trees(max_joints=4),
    width=st.floats(0.01, 20.0),
    offset=st.floats(-1.0, 1.0),
    saturation=st.sampled_from(["clip", "stretch", "scale"]),
)
def test_random_robot_control_is_finite_and_within_limits(spec, width, offset, saturation):
    robot = load(spec)
    rng = np.random.default_rng(spec.seed)
    man = StateManifold(robot)
    cost = QuadraticCost(robot, Q=1.0, x_goal=man.random_state(rng, 0.0))
    problem = ControlProblem(robot, cost, horizon=0.05, dt=0.01)
    lo = np.full(robot.nu, offset * width - width)
    hi = lo + width * rng.uniform(0.5, 2.0, size=robot.nu)
    ctl = NVC(problem, R=0.1, gamma=0.5, k=0.5, u_min=lo, u_max=hi, saturation=saturation)
    x = man.random_state(rng, velocity_scale=2.0)
    for i in range(3):
        u = ctl(i * ctl.dt, x)
        _check_update(ctl, u, lo, hi)
        x = problem.discretization.step(x, u)


# --------------------------------------------------------------------------- non-finite fallback
def _default_first(ctl, U_init, call_index):
    """The control the fallback must return at a given call: the shifted initial plan."""
    return np.clip(U_init[min(call_index, len(U_init) - 1)], ctl.u_min, ctl.u_max)


@pytest.mark.parametrize("what", ["p", "J", "both"])
def test_nonfinite_gradient_falls_back_to_default_control(cartpole, monkeypatch, what):
    U_init = np.linspace(-3.0, 3.0, cartpole.N)[:, None]
    ctl = _nvc(cartpole, u_min=-20.0, u_max=20.0, U_init=U_init)
    real = cartpole.evaluate_adjoint

    def broken(x0, U):
        sol = real(x0, U)
        J = np.nan if what in ("J", "both") else sol.J
        p = np.full_like(sol.p, np.nan) if what in ("p", "both") else sol.p
        return AdjointSolution(J=J, X=sol.X, rho=sol.rho, gradient=p * cartpole.dt, p=p)

    real_fast = cartpole.evaluate_nvc_update

    def broken_fast(x0, U, *args):  # the compiled update of the same numbers
        out = real_fast(x0, U, *args)
        if out is None:
            return None
        J, p, w, predicted = out
        J = np.nan if what in ("J", "both") else J
        p = np.full_like(p, np.nan) if what in ("p", "both") else p
        return J, p, w, predicted

    monkeypatch.setattr(cartpole, "evaluate_adjoint", broken)
    monkeypatch.setattr(cartpole, "evaluate_nvc_update", broken_fast)
    x = cartpole.robot.state({"hinge": 2.0})
    for i in range(3):
        u = ctl(i * ctl.dt, x)
        assert ctl.last_info.status == "nonfinite"
        assert not ctl.last_info.accepted
        np.testing.assert_array_equal(u, _default_first(ctl, U_init, i))


def test_nonfinite_line_search_cost_is_never_accepted(cartpole, monkeypatch):
    """A candidate whose rollout is not finite (here: every candidate) is rejected: the default is kept."""
    U_init = np.full((cartpole.N, 1), 1.5)
    ctl = _nvc(cartpole, u_min=-20.0, u_max=20.0, U_init=U_init)
    monkeypatch.setattr(cartpole, "evaluate_cost", lambda x0, U: float("nan"))
    if hasattr(cartpole, "evaluate_cost_by_sweep"):
        monkeypatch.setattr(cartpole, "evaluate_cost_by_sweep", lambda x0, U: float("nan"))
    u = ctl(0.0, cartpole.robot.state({"hinge": 2.0}))
    assert ctl.last_info.status == "no_decrease"
    assert not ctl.last_info.accepted
    np.testing.assert_array_equal(u, [1.5])


def test_nonfinite_improvement_is_replaced_by_default(cartpole, monkeypatch):
    """Whatever a controller's ``improve`` returns, a non-finite plan never leaves the base class."""
    U_init = np.full((cartpole.N, 1), -2.0)
    ctl = _nvc(cartpole, U_init=U_init)
    real = ctl.improve

    def poisoned(x0, V):
        U, info = real(x0, V)
        return np.full_like(U, np.inf), info

    monkeypatch.setattr(ctl, "improve", poisoned)
    u = ctl(0.0, cartpole.robot.state({"hinge": 2.0}))
    assert ctl.last_info.status == "nonfinite"
    np.testing.assert_array_equal(u, [-2.0])
    assert np.all(np.isfinite(ctl.plan))


@pytest.mark.parametrize("speed", [1e150, 1e200, 1e300])
def test_state_that_blows_up_the_dynamics_falls_back(cartpole, speed):
    """A finite state whose rollout overflows: ``J = inf`` -> default control, status "nonfinite"."""
    ctl = _nvc(cartpole, u_min=-20.0, u_max=20.0)
    x = cartpole.robot.state({"hinge": 1.0}, {"hinge": speed})
    with np.errstate(all="ignore"):
        u = ctl(0.0, x)
    assert ctl.last_info.status == "nonfinite"
    np.testing.assert_array_equal(u, [0.0])


# --------------------------------------------------------------------------- line search
def test_line_search_never_accepts_an_increase_over_a_closed_loop_run():
    """The Table II swing-up (horizon 2.2 s, 440 steps) for 150 control steps."""
    params = CartPoleParams(duration=0.75)
    problem = cartpole_problem(params)
    ctl = NVC(
        problem,
        R=params.nvc.R,
        gamma=params.nvc.gamma,
        k=params.nvc.k,
        max_backtracks=params.nvc.max_backtracks,
        u_min=-params.u_max,
        u_max=params.u_max,
    )
    result = simulate(ctl, problem.robot.state({"hinge": np.pi}), params.duration)
    assert result.status == "completed"
    assert result.costs.size == 150
    assert np.all(result.costs <= result.default_costs)
    assert np.all(result.costs[result.accepted] < result.default_costs[result.accepted])
    assert result.accepted.mean() > 0.5  # the property is not vacuous
    assert np.all(np.abs(result.controls) <= params.u_max)


@pytest.mark.parametrize("dJ_min", [1e-3, 1.0])
def test_line_search_honours_required_decrease(cartpole, dJ_min):
    ctl = _nvc(cartpole, u_min=-20.0, u_max=20.0, dJ_min=dJ_min)
    result = simulate(ctl, cartpole.robot.state({"hinge": 2.5}), 0.5)
    dec = result.default_costs - result.costs
    assert np.all(dec[result.accepted] > dJ_min)
    assert np.all(dec[~result.accepted] == 0.0)


# --------------------------------------------------------------------------- divergence
def test_simulate_reports_velocity_beyond_bound(cartpole):
    """A deliberately too weak controller (|u| <= 1 mN) lets the pole fall past the bound."""
    ctl = _nvc(cartpole, u_min=-1e-3, u_max=1e-3)
    result = simulate(ctl, cartpole.robot.state({"hinge": 0.3}), 5.0, max_velocity=3.0)
    assert result.diverged
    assert result.status is RunStatus.DIVERGED and result.status_text.startswith("diverged: |v| = ")
    assert "> 3" in result.reason
    assert result.times[-1] < 5.0
    assert np.abs(result.states[-1, cartpole.robot.nq :]).max() > 3.0
    assert len(result.times) == len(result.states) == result.controls.shape[0] + 1


def test_simulate_reports_nonfinite_state_without_raising(cartpole):
    """A state whose dynamics overflow within a few steps: status, not an exception."""
    ctl = _nvc(cartpole, u_min=-20.0, u_max=20.0)
    x0 = cartpole.robot.state({"hinge": 1.0}, {"hinge": 1e150})
    with np.errstate(all="ignore"):
        result = simulate(ctl, x0, 1.0, max_velocity=1e308)
    assert result.status is RunStatus.DIVERGED, result.status_text
    assert result.status_text.startswith("diverged: non-finite state at t = "), result.status_text
    assert not np.all(np.isfinite(result.states[-1]))
    assert np.all(np.isfinite(result.states[:-1]))
    assert np.all(np.isfinite(result.controls))
    assert result.summary()["status"] == result.status_text


def test_simulate_reports_a_plant_that_returns_nan(cartpole):
    class Failing:
        def __init__(self, after):
            self.calls, self.after = 0, after

        def step(self, x, u):
            self.calls += 1
            return cartpole.discretization.step(x, u) * (np.nan if self.calls > self.after else 1.0)

    ctl = _nvc(cartpole)
    result = simulate(ctl, cartpole.robot.state({"hinge": 2.0}), 1.0, plant=Failing(after=7))
    assert result.status_text == "diverged: non-finite state at t = 0.080 s"
    assert result.controls.shape == (8, 1)


# --------------------------------------------------------------------------- determinism
def _run(problem_factory, x0, duration, **kw):
    problem = problem_factory()
    ctl = _nvc(problem, **kw)
    return ctl, simulate(ctl, x0, duration)


@pytest.mark.parametrize("saturation", ["clip", "qp"])
def test_same_run_twice_is_bitwise_identical(saturation):
    robot = cartpole_robot(20.0)
    x0 = robot.state({"hinge": 2.8}, {"hinge": -0.3})

    def factory():
        return cartpole_problem(SHORT, robot)

    ctl, a = _run(factory, x0, 0.5, u_min=-20.0, u_max=20.0, saturation=saturation)
    _, b = _run(factory, x0, 0.5, u_min=-20.0, u_max=20.0, saturation=saturation)
    ctl.reset()
    c = simulate(ctl, x0, 0.5)
    for other in (b, c):
        assert other.states.tobytes() == a.states.tobytes()
        assert other.controls.tobytes() == a.controls.tobytes()
        assert other.costs.tobytes() == a.costs.tobytes()
        assert other.status == a.status


def test_random_robot_run_twice_is_bitwise_identical():
    from test_properties import JointSpec, LinkSpec, TreeSpec

    eye = 0.05 * np.eye(3)
    links = [LinkSpec(f"link{i}", 1.0 + 0.2 * i, (0.0, 0.0, 0.1), eye) for i in range(4)]
    joints = [
        JointSpec("joint1", "revolute", 0, (0.0, 1.0, 0.0), (0.0, 0.0, 0.2), (0.0, 0.0, 0.0)),
        JointSpec("joint2", "continuous", 1, (0.6, 0.0, 0.8), (0.1, 0.0, 0.2), (0.3, 0.0, 0.0)),
        JointSpec("joint3", "prismatic", 1, (0.0, 0.0, 1.0), (0.0, 0.1, 0.0), (0.0, 0.2, 0.0)),
    ]
    spec = TreeSpec(links, joints, floating=True, seed=7)

    def once():
        robot = load(spec)
        man = StateManifold(robot)
        rng = np.random.default_rng(spec.seed)
        cost = QuadraticCost(robot, Q=1.0, x_goal=man.random_state(rng, 0.0))
        problem = ControlProblem(robot, cost, horizon=0.1, dt=0.01, scheme="rk4")
        ctl = NVC(problem, R=0.1, gamma=0.5, k=0.5, u_min=-5.0, u_max=5.0)
        return simulate(ctl, man.random_state(rng, 1.0), 0.3)

    a, b = once(), once()
    assert a.status == b.status == "completed"
    assert a.states.tobytes() == b.states.tobytes()
    assert a.controls.tobytes() == b.controls.tobytes()


def test_simulate_reports_a_disturbance_that_returns_nan(cartpole):
    def kick(t, x):
        return x * np.nan if t > 0.045 else x

    result = simulate(_nvc(cartpole), cartpole.robot.state({"hinge": 2.0}), 0.2, disturbance=kick)
    assert result.status_text == "diverged: non-finite state after the disturbance at t = 0.050 s"
    assert result.controls.shape == (5, 1)
    assert np.all(np.isfinite(result.states))


def test_statuses_are_typed_and_read_as_their_text():
    import json

    from nvc_pin import UpdateStatus

    for member, text in ((RunStatus.COMPLETED, "completed"), (RunStatus.STOPPED, "stopped"),
                         (UpdateStatus.NO_DECREASE, "no_decrease")):
        assert member == text and str(member) == f"{member}" == text and json.dumps(member) == f'"{text}"'
    assert RunStatus("diverged") is RunStatus.DIVERGED
    with pytest.raises(ValueError):
        UpdateStatus("fine")
