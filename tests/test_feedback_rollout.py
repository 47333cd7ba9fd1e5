"""The pre-stabilised rollout: its exact gradient, its compiled paths, its gains, and the robust
cart-pole NVC that runs on it, on plants that are not the controller's model."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_robot, require_native, twin_plan_tolerance

from nvc_pin.checks.check import FEEDBACK_LIMIT
from nvc_pin.checks.feedback import feedback_gradient_row, primed_point
from nvc_pin.checks.samples import generator, input_inertia
from nvc_pin.control import NVC, NVCSettings
from nvc_pin.control.feedback_rollout import FeedbackRollout, riccati_gains
from nvc_pin.dynamics.euler import SemiImplicitEuler
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import ModelPlant, MujocoPlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, cartpole_problem, initial_state, inversion_outcome


def _primed(generated, native_paths: bool, rng, u_max: float = 20.0) -> tuple[FeedbackRollout, np.ndarray]:
    """A feedback rollout with a nominal and gains from a random plan, and a state off that nominal."""
    p = CartPoleParams(generated=generated, u_max=u_max)
    problem = cartpole_problem(p)
    lo, hi = np.full(1, -u_max), np.full(1, u_max)
    fb = FeedbackRollout(problem, lo, hi, weight=20.0, backend="auto" if native_paths else "python")
    robot = problem.robot
    x0 = initial_state(robot, 0.3)
    V = rng.normal(0.0, 3.0, (problem.N, 1))
    X, U, _ = fb.rollout(x0, V)
    fb.update(X, U)
    x1 = initial_state(robot, 0.32)
    x1[3] = 0.05
    return fb, x1


def _feedback_problem(robot, cost, dt: float, steps: int, backend: str) -> ControlProblem:
    """A problem of ``steps`` steps with ``cost``: on the pure-Python Euler step (``backend="python"``),
    or on the compiled one with the model's generated step (``"compiled"``)."""
    compiled = backend == "compiled"
    disc = SemiImplicitEuler(robot, dt, backend=backend, generated="auto" if compiled else False)
    return ControlProblem(robot, cost, steps * dt, dt, discretization=disc)


def _check_feedback_gradient(problem, u_max, backend: str, label: str, weight=None, states: int = 3):
    """The checker's row of ``dJ/dV`` (:func:`nvc_pin.checks.feedback.feedback_gradient_row`), and the
    check that its random points had the feedback active and some inputs clipped and some free."""
    row = feedback_gradient_row(problem, -u_max, u_max, backend=backend, label=label, states=states, weight=weight)
    assert row.passed and row.ratio < 0.5 and row.states == states, row
    w = 1.0 / input_inertia(problem.robot) ** 2 if weight is None else weight
    fb = FeedbackRollout(problem, -u_max, u_max, weight=w, backend=backend)
    for s in range(states):  # the same points, drawn again
        x1, V = primed_point(fb, generator(0, "feedback", s))
        _, _, S = fb.rollout(x1, V)
        assert (S == 0).any() and (S == 1).any(), S
        assert np.abs(fb.K).max() > 0 and np.abs(StateManifold(problem.robot).difference(fb.Xbar[0], x1)).max() > 0
    return row


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_closed_loop_gradient_matches_central_differences(backend):
    """dJ/dV through the feedback, the clipping and the control cost equals the central difference of
    the very cost the line search compares (the cart-pole, one input; three random plans)."""
    compiled = backend == "compiled"
    if compiled:
        require_native("euler_sweeps", "ilqr_passes")
    p = CartPoleParams(generated="auto" if compiled else False)
    base = cartpole_problem(p)
    problem = _feedback_problem(base.robot, base.cost_model, base.dt, 40, backend)
    if compiled:
        assert problem.discretization.uses_generated  # the costates come by the generated VJP
    _check_feedback_gradient(problem, np.full(1, p.u_max), backend, "cartpole")


@pytest.mark.parametrize("backend", ["python", "compiled"])
@pytest.mark.parametrize("name", ["ur5", "finger_edu"])
def test_closed_loop_gradient_with_several_inputs(name, backend):
    """The same on a reach's problem (nvc_pin.systems.reach: its cost with the gravity-torque
    reference and the limit wall, its gains' weight) of the UR5 (6 inputs) and the finger (3), on
    the Python and the compiled path. The limits are the goal's gravity torque plus three times the
    inertia each input drives (the URDFs' 150 and 1000 N m would let a random plan throw the
    finger's 10 g links about), so that some inputs clip."""
    from nvc_pin.systems.reach import offset_goal, reach_problem, start_posture

    if backend == "compiled":
        require_native("euler_sweeps", "ilqr_passes")
    robot = load_robot(name)
    reach = reach_problem(robot, offset_goal(robot, start_posture(robot)), generated=False)
    problem = _feedback_problem(robot, reach.problem.cost_model, reach.problem.dt, 12, backend)
    weight = reach.settings.nvc.feedback_weight  # the reach's own gains
    u_max = np.abs(reach.controller_kwargs["u_goal"]) + FEEDBACK_LIMIT * input_inertia(robot)
    _check_feedback_gradient(problem, u_max, backend, name, weight)


def test_feedback_clips_and_saturated_inputs_get_no_gain(rng):
    """With a tight limit some controls clip; those steps carry no feedback gain (no feedback
    through a saturated input) and a zero gradient."""
    fb, x1 = _primed(False, False, rng, u_max=2.0)
    X, U, S = fb.rollout(x1, rng.normal(0.0, 3.0, (fb.problem.N, 1)))
    assert (S == 0).any() and (S == 1).any()
    assert np.all(np.abs(U) <= 2.0)
    fb.update(X, U)
    at_limit = np.abs(U[:, 0]) >= 2.0
    assert np.all(fb.K[at_limit] == 0.0)
    assert np.any(fb.K[~at_limit] != 0.0)


def test_compiled_rollout_and_costates_equal_the_reference(rng):
    """The compiled closed-loop rollout (generated step) and its VJP costates agree with the
    Python loop and the Jacobian-based recursion on the same discretization."""
    require_native("euler_sweeps", "ilqr_passes")
    fast, x1 = _primed("auto", True, rng)
    assert fast.problem.discretization.uses_generated
    slow = FeedbackRollout(fast.problem, fast.u_min, fast.u_max, weight=20.0, backend="python")
    slow.Xbar, slow.K[:] = fast.Xbar.copy(), fast.K
    V = rng.normal(0.0, 3.0, (fast.problem.N, 1))
    Xf, Uf, Sf = fast.rollout(x1, V)
    Xs, Us, Ss = slow.rollout(x1, V)
    assert np.array_equal(Sf, Ss)
    assert np.max(np.abs(Xf - Xs)) <= 1e-12 * (1 + np.abs(Xs).max())
    assert np.max(np.abs(Uf - Us)) <= 1e-12 * (1 + np.abs(Us).max())
    a, _ = fast.adjoint(x1, V)
    b, _ = slow.adjoint(x1, V)
    assert a.J == pytest.approx(b.J, rel=1e-12)
    assert np.max(np.abs(a.gradient - b.gradient)) <= 1e-9 * np.abs(b.gradient).max()
    assert np.max(np.abs(a.rho - b.rho)) <= 1e-9 * np.abs(b.rho).max()


def test_compiled_gains_equal_the_python_riccati(rng):
    """The gains from the compiled Riccati pass equal :func:`riccati_gains`."""
    require_native("ilqr_passes")
    fb, _ = _primed(False, True, rng)
    assert fb.uses_native_gains
    p = fb.problem
    X = fb.Xbar
    U = rng.normal(0.0, 3.0, (p.N, 1))
    fb.update(p.rollout(X[0], U), U)
    _, Fx, Fu = p.discretization.rollout_jacobians(X[0], U)
    K = np.zeros_like(fb.K)
    lo, hi = fb.u_min - U, fb.u_max - U
    riccati_gains(Fx.copy(), Fu.copy(), fb._lxx, fb._luu, (lo < 0) & (hi > 0), K)
    assert np.max(np.abs(K - fb.K)) <= 1e-9 * np.abs(K).max()


def test_gains_stabilise_the_upright_linearisation():
    """Along the upright at rest the gains make the closed-loop step stable (|eig| < 1), while the
    open-loop step is unstable: the reason the rollout is well conditioned."""
    p = CartPoleParams(generated=False)
    problem = cartpole_problem(p)
    fb = FeedbackRollout(problem, np.full(1, -20.0), np.full(1, 20.0), backend="python")
    x_up = initial_state(problem.robot, 0.0)
    U = np.zeros((problem.N, 1))
    fb.update(problem.rollout(x_up, U), U)
    _, A, B = problem.discretization.step_jacobians(x_up, np.zeros(1))
    assert np.abs(np.linalg.eigvals(A)).max() > 1.0
    assert np.abs(np.linalg.eigvals(A + B @ fb.K[0])).max() < 1.0


def test_feedback_rollout_needs_valid_options():
    cp = cartpole_problem(CartPoleParams(generated=False))
    with pytest.raises(InvalidParameter, match="rollout"):
        NVC(cp, rollout="closed")
    with pytest.raises(InvalidParameter, match="feedback_weight"):
        NVC(cp, rollout="feedback", feedback_weight=-1.0)
    with pytest.raises(InvalidParameter, match="gain_every"):
        NVC(cp, rollout="feedback", gain_every=0)


def test_paper_setting_is_table_two():
    p = CartPoleParams.paper()
    assert (p.horizon, p.nvc.gamma, p.nvc.rollout, p.R_u, p.terminal_R, p.nvc.iterations) == (2.2, 0.003, "open", None,
                                                                                              None, 1)
    robust = CartPoleParams()
    assert robust.nvc.rollout == "feedback" and robust.terminal_R is not None


def test_robust_nvc_balances_a_heavier_pole_on_rk4():
    """From theta0 = 0.05 rad, on an RK4 plant (5 substeps) whose pole is 20 % heavier than the
    model's, the robust NVC brings the pole up and holds it (the paper's setting does not)."""
    ctl = cartpole_nvc()
    robot = ctl.problem.robot
    plant = ModelPlant(robot, ctl.dt, "rk4", 5, scale_mass={"pole": 1.2})
    res = simulate(ctl, initial_state(robot, 0.05), 3.0, plant=plant)
    out = inversion_outcome(res)
    assert out["success"], out
    paper = cartpole_nvc(CartPoleParams.paper())
    res_paper = simulate(paper, initial_state(robot, 0.05), 3.0, plant=plant)
    assert not inversion_outcome(res_paper)["success"]


def test_robust_nvc_inverts_on_mujoco():
    """From hanging (theta0 = pi) at 20 N on MuJoCo loading the same URDF (RK4, 1 ms)."""
    pytest.importorskip("mujoco", reason="the MuJoCo plant needs pip install 'nvc_pin[mujoco]'")
    ctl = cartpole_nvc()
    robot = ctl.problem.robot
    plant = MujocoPlant(project_urdf("cartpole"), robot, ctl.dt)
    res = simulate(ctl, initial_state(robot, np.pi), 12.0, plant=plant)
    out = inversion_outcome(res)
    assert out["success"], out


def _nvc_pair(**changes) -> tuple[NVC, NVC]:
    """The robust cart-pole NVC twice (``changes`` applied): one on the compiled update, one on the
    Python loop over the same compiled rollouts."""
    from dataclasses import replace

    nvc = NVCSettings.robust(**{k: v for k, v in changes.items() if k != "u_max"})
    p = replace(CartPoleParams(u_max=changes.get("u_max", CartPoleParams.u_max)), nvc=nvc)
    fast, slow = cartpole_nvc(p), cartpole_nvc(p, backend="python")
    assert (fast.backend, slow.backend) == ("compiled", "python")
    return fast, slow


@pytest.mark.parametrize("changes", [{}, {"iterate": "always", "first_step": "full", "gamma": 0.1},
                                     {"step_memory": True}, {"u_max": 5.0}])
def test_compiled_update_equals_the_python_loop(changes):
    """The update in one compiled call takes the same decisions as the Python loop (same
    iterations, backtracks, evaluations, status), and its plan and costs agree to rounding, over
    a closed loop from hanging on an RK4 plant (swing-up and balance; several settings)."""
    require_native("euler_sweeps", "ilqr_passes")
    fast, slow = _nvc_pair(**changes)
    robot = fast.problem.robot
    plant = ModelPlant(robot, fast.dt, "rk4", 5)
    x = initial_state(robot, np.pi)
    compared = 0
    for i in range(160):
        uf = fast(i * fast.dt, x)
        us = slow(i * slow.dt, x)
        a, b = fast.last_info, slow.last_info
        assert a.compiled and not b.compiled  # step 0 too: before a nominal, the kernel runs without feedback
        assert (a.iterations, a.backtracks, a.status, a.accepted) == (b.iterations, b.backtracks, b.status, b.accepted)
        assert a.evaluations == b.evaluations
        assert a.J == pytest.approx(b.J, rel=1e-9, abs=1e-12)
        assert np.max(np.abs(fast.plan - slow.plan)) <= twin_plan_tolerance(slow, x)
        assert np.max(np.abs(uf - us)) <= 1e-8 * (1.0 + np.abs(us).max())
        compared += a.iterations
        slow.plan, slow.feedback.Xbar, slow.feedback.K[:] = fast.plan.copy(), fast.feedback.Xbar.copy(), fast.feedback.K
        x = plant.step(x, uf)
    assert compared > 160  # several iterations per step happened (the swing-up)


def test_interpolated_beta_skips_the_halvings_the_parabola_rules_out():
    """phi(s) = J - pred s + c s^2 through the failed full step: the next beta is the first whose
    k^beta is at most the minimiser; no skip without a convex model or a finite cost."""
    from nvc_pin.control.line_search import interpolated_beta

    J, pred = 10.0, 4.0
    # J(1) = 30: c = 30 - 10 + 4 = 24, s* = 4 / 48 = 1/12: 0.5^4 = 0.0625 <= 1/12 < 0.5^3
    assert interpolated_beta(J, pred, 1.0, 30.0, 0.5, 1) == 4
    # a mild failure (J(1) = 10.5, c = 4.5, s* = 0.44) keeps the plain next halving
    assert interpolated_beta(J, pred, 1.0, 10.5, 0.5, 1) == 2
    assert interpolated_beta(J, pred, 1.0, 5.0, 0.5, 1) == 1  # not convex (c < 0)
    assert interpolated_beta(J, pred, 1.0, float("inf"), 0.5, 1) == 1
    assert interpolated_beta(J, 0.0, 1.0, 30.0, 0.5, 1) == 1


def test_nvc_iteration_options_are_checked():
    cp = cartpole_problem(CartPoleParams(generated=False))
    with pytest.raises(InvalidParameter, match="iterate"):
        NVC(cp, rollout="feedback", iterate="forever")
    with pytest.raises(InvalidParameter, match="first_step"):
        NVC(cp, rollout="feedback", first_step="guess")
    assert NVC(cp, iterate="until_fit", first_step="interpolate").settings.rollout == "open"  # every rollout takes them
    with pytest.raises(InvalidParameter, match="fit_ratio"):
        NVC(cp, rollout="feedback", fit_ratio=1.5)
