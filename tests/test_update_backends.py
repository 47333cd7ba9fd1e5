"""NVC's two twins of the update, chosen once per controller: which one runs, the typed refusal of
``backend="compiled"`` where it cannot run, and the options that the one Python loop of Algorithm I
takes on both rollouts."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_native

from nvc_pin.control import NVC
from nvc_pin.control.compiled_update import compiled_feedback_unavailable, compiled_open_unavailable
from nvc_pin.control.line_search import interpolated_beta
from nvc_pin.exceptions import NativeUnavailable
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.plants import ModelPlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, cartpole_problem, initial_state


def test_the_robust_cartpole_runs_the_compiled_twin():
    require_native("euler_sweeps", "codegen", "ilqr_passes")
    auto = cartpole_nvc()
    assert auto.backend == "compiled" and cartpole_nvc(backend="compiled").backend == "compiled"
    assert cartpole_nvc(backend="python").backend == "python"
    x = initial_state(auto.problem.robot, np.pi)
    auto(0.0, x)
    assert auto.last_info.compiled  # no nominal yet: the kernel runs without feedback
    assert auto.feedback.Xbar is not None  # and its trajectory became the nominal
    auto(auto.dt, x)
    assert auto.last_info.compiled


@pytest.mark.parametrize("option, value, named", [
    ("saturation", "qp", "saturation='qp'"),
    ("saturation", "scale", "saturation='scale'"),
    ("variant", "control", "variant='control'"),
    ("alpha", "eq16", "alpha='eq16'"),
])
def test_compiled_refuses_settings_without_a_compiled_twin(option, value, named):
    require_native("euler_sweeps", "codegen")
    with pytest.raises(NativeUnavailable, match=rf"backend='compiled' cannot run: {named}"):
        cartpole_nvc(backend="compiled", **{option: value})
    assert cartpole_nvc(**{option: value}).backend == "python"  # "auto" takes the Python twin


def test_compiled_refuses_a_discretization_without_compiled_loops():
    p = CartPoleParams()
    problem = cartpole_problem(p)
    python_problem = ControlProblem(problem.robot, problem.cost_model, problem.horizon, problem.dt,
                                    scheme="rk4")
    for rollout in ("feedback", "open"):
        with pytest.raises(NativeUnavailable, match="rk4 discretization has no compiled sweeps"):
            NVC(python_problem, backend="compiled", rollout=rollout)
        assert NVC(python_problem, rollout=rollout).backend == "python"


def test_the_open_rollout_with_a_control_cost_has_no_compiled_pass():
    require_native("euler_sweeps")
    problem = cartpole_problem(CartPoleParams.paper(generated=False))
    cost = problem.cost_model
    with_ru = QuadraticCost(problem.robot, cost.Q, cost.x_goal, P=cost.P, R_u=0.2)
    ru_problem = ControlProblem(problem.robot, with_ru, problem.horizon, problem.dt)
    settings = NVC(problem).settings
    assert compiled_open_unavailable(problem, settings) is None
    assert "no compiled form without a control cost" in compiled_open_unavailable(ru_problem, settings)
    assert "rollout='open'" in compiled_feedback_unavailable(problem, settings)
    with pytest.raises(NativeUnavailable, match="QuadraticCost"):
        NVC(ru_problem, backend="compiled")


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_open_rollout_takes_until_fit_and_interpolate(backend):
    """The options that once needed the feedback rollout run on the open rollout: every accepted step
    decreases J, until_fit stops early once the model held, and the second candidate of a failed
    search is the interpolated one."""
    if backend == "compiled":
        require_native("euler_sweeps")
    p = CartPoleParams.paper(generated=False)
    ctl = cartpole_nvc(p, backend=backend, iterations=3, iterate="until_fit", first_step="interpolate")
    plain = cartpole_nvc(p, backend=backend, iterations=3)
    assert ctl.backend == plain.backend == backend
    robot = ctl.problem.robot
    plant = ModelPlant(robot, ctl.dt, "rk4", 5)
    x = initial_state(robot, np.pi)
    early, evaluations, plain_evaluations = 0, 0, 0
    for i in range(80):
        u = ctl(i * ctl.dt, x)
        info = ctl.last_info
        if info.accepted:
            assert info.J < info.J_default
            early += info.iterations < 3
        evaluations += info.evaluations
        plain(i * plain.dt, x)
        plain_evaluations += plain.last_info.evaluations
        x = plant.step(x, u)
    assert early > 0
    assert evaluations != plain_evaluations


def test_interpolated_second_candidate_on_the_open_rollout(monkeypatch):
    """On the open rollout, a search whose first candidate fails asks interpolated_beta for its next
    beta, from the first candidate's step and cost, and goes on from there."""
    import nvc_pin.control.nvc as nvc_module

    calls: list[tuple[float, int]] = []

    def recording(J, predicted, step, J_step, k, following):
        beta = interpolated_beta(J, predicted, step, J_step, k, following)
        calls.append((step, beta))
        return beta

    monkeypatch.setattr(nvc_module, "interpolated_beta", recording)
    ctl = cartpole_nvc(CartPoleParams.paper(generated=False), backend="python", first_step="interpolate")
    x = initial_state(ctl.problem.robot, np.pi)
    checked = 0
    for i in range(150):
        calls.clear()
        ctl(i * ctl.dt, x)
        info = ctl.last_info
        assert len(calls) <= 1  # one iteration: at most one failed first candidate
        if calls:
            step, beta = calls[0]
            assert step == ctl.settings.k ** info.beta0 and beta >= info.beta0 + 1
            if info.accepted:
                assert info.backtracks >= beta
                checked += 1
        x = ctl.problem.discretization.step(x, ctl.plan[0])
    assert checked > 0


def test_the_compiled_update_is_three_python_calls_deep(monkeypatch):
    """From the controller's call to the compiled kernel: the controller, NVC.improve and the compiled
    twin, nothing else on the way (the settings are bound once, not rebuilt per call)."""
    import sys

    from nvc_pin.backends import native

    require_native("euler_sweeps", "codegen", "ilqr_passes")
    module = native.load()
    kernel = module.feedback_nvc_update
    chains: list[list[str]] = []

    def spy(*args):
        chain, f = [], sys._getframe(1)
        while f is not None and f.f_code.co_name != "test_the_compiled_update_is_three_python_calls_deep":
            chain.append(f.f_code.co_qualname)
            f = f.f_back
        chains.append(chain[::-1])
        return kernel(*args)

    monkeypatch.setattr(module, "feedback_nvc_update", spy)
    ctl = cartpole_nvc()
    x = initial_state(ctl.problem.robot, np.pi)
    ctl(0.0, x)  # the first step, before a nominal exists, too
    ctl(ctl.dt, x)
    assert ctl.last_info.compiled
    assert chains == [["RecedingHorizonController.__call__", "NVC.improve", "CompiledFeedbackUpdate.__call__"]] * 2
