"""Backward steps: the touchdown guard's ``backward`` option (a start falling backward catches
itself with its swing foot behind the stance foot), on the Python and the compiled path."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.systems.biped import model as biped
from tests.conftest import leaning_state, require_native


@pytest.fixture(scope="module")
def robot():
    return biped.make_robot()


def _behind(q2dot: float, q1dot: float = 0.0) -> np.ndarray:
    """Stance leg leaning back (``q1 = -0.05``, toe at the origin) and turning at ``q1dot``
    [rad/s], the swing leg's toe 0.25 m behind the stance toe and 19 mm above the ground, the
    swing leg turning at ``q2dot`` [rad/s]."""
    x = np.zeros(10)
    q1, q2 = -0.05, 0.2
    x[0], x[1], x[2], x[3] = np.sin(q1), np.cos(q1), q1, q2
    x[7], x[8] = q1dot, q2dot
    x[5], x[6] = np.cos(q1) * q1dot, -np.sin(q1) * q1dot
    return x


def test_guard_arms_a_backward_step_only_when_asked_and_moving_back(robot):
    on = biped.make_system(robot, backward=True).guard
    off = biped.make_system(robot).guard
    back, fwd = _behind(1.0), _behind(-1.0)
    sw, st = on.feet(back[:5])
    assert sw[0] - st[0] < -0.2 and sw[2] > 0.0
    assert on.swing_velocity(back)[0] < 0 < on.swing_velocity(fwd)[0]
    assert on.armed(back) and not off.armed(back)
    assert not on.armed(fwd) and not off.armed(fwd)  # behind but moving forward: a forward gait's swing


def _first_event(disc, x, u, steps=60):
    for i in range(steps):
        disc.events = []
        x = disc.step(x, u)
        if disc.events:
            return i, x
    return None, x


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_backward_step_is_a_touchdown_with_backward_steps(robot, backend):
    """Falling backward (stance rate -1 rad/s, no torque), the swing foot comes down behind: a
    touchdown (legs relabelled, the new stance toe behind the hip) with ``backward=True``, none
    without (the foot passes through the ground)."""
    if backend == "compiled":
        require_native("hybrid_sweeps")
    u = np.zeros(2)
    on = biped.make_hybrid_discretization(robot, 0.01, backend=backend, backward=True)
    off = biped.make_hybrid_discretization(robot, 0.01, backend=backend)
    assert on.uses_native == off.uses_native == (backend == "compiled")
    i, x = _first_event(on, _behind(0.0, -1.0), u)
    assert i is not None
    stance, swing = biped.feet(robot, x)
    assert abs(stance[2]) < 1e-4 and stance[0] < x[0]  # new stance toe on the ground, behind the hip
    j, _ = _first_event(off, _behind(0.0, -1.0), u)
    assert j is None


def test_compiled_backward_step_equals_the_python_path(robot):
    require_native("hybrid_sweeps")
    u = np.zeros(2)
    fast = biped.make_hybrid_discretization(robot, 0.01, backend="compiled", backward=True)
    slow = biped.make_hybrid_discretization(robot, 0.01, backend="python", backward=True)
    (i, xf), (j, xs) = _first_event(fast, _behind(0.0, -1.0), u), _first_event(slow, _behind(0.0, -1.0), u)
    assert i == j is not None and np.abs(xf - xs).max() < 1e-9


def test_a_backward_fall_walks_in_the_prediction_only_by_a_backward_step(robot):
    """Falling backward (xi = -0.02 - 0.15 / sqrt(9.81) = -0.068 rad), the paper's loop falls; a kick
    that swings the swing leg back walks (forward steps after a backward one) when the guard
    counts backward steps, and does not with the forward-only guard."""
    from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams
    from nvc_pin.systems.biped.startup import BACKWARD_KICKS, StartupKick, predict

    x0 = leaning_state(-0.02, -0.15)
    kick = StartupKick(-10.0, 15.0, 0.1)
    assert kick in BACKWARD_KICKS
    out = {}
    for back in (True, False):
        loop = BipedLoop(BipedParams(backward_steps=back))
        model = biped.make_hybrid_discretization(robot, 0.01, backward=back)
        out[back] = [predict(loop.make_controller, model, x0, k, 0.01, 30.0, seconds=5.0, touchdowns=3)
                     for k in (StartupKick(), kick)]  # fmt: skip
    assert not out[True][0]["walked"] and not out[False][0]["walked"]
    assert out[True][1]["walked"] and out[True][1]["all_touchdowns"] > out[True][1]["touchdowns"]
    assert not out[False][1]["walked"] and out[False][1]["all_touchdowns"] == out[False][1]["touchdowns"]


def test_backward_steps_default_on_for_standing_starts_off_for_the_walk():
    """``run biped`` keeps the forward-only guard (the figures of the walk); ``biped-starts``
    counts backward steps and tries the backward kicks, on either plant."""
    from nvc_pin.cli.biped import _params
    from nvc_pin.cli.main import build_parser
    from nvc_pin.experiments.biped.walk import BipedParams

    parser = build_parser()
    assert not _params(parser.parse_args(["run", "biped"])).backward_steps
    starts = _params(parser.parse_args(["biped-starts"]))
    assert starts.backward_steps and starts.startup == "predict"
    assert (starts.startup_scheme, starts.startup_substeps) == ("rk4", 2)  # as the hybrid plant integrates
    assert not _params(parser.parse_args(["biped-starts", "--backward-steps", "off"])).backward_steps
    assert BipedParams().backward_steps is False
    assert BipedParams(plant="mujoco", backward_steps=True).backward_steps


def test_forward_only_prediction_counts_as_before(robot):
    """With the forward-only guard every touchdown advances the stance toe: the forward-progress
    count equals the touchdown count (the old criterion). The kick is one that walks with the
    paper's one iteration per control step."""
    from nvc_pin.control import NVCSettings
    from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams
    from nvc_pin.systems.biped.startup import StartupKick, predict

    loop = BipedLoop(BipedParams(nvc=NVCSettings.biped(iterations=1)))
    model = biped.make_hybrid_discretization(robot, 0.01)
    x0 = leaning_state(0.1, 0.0)
    p = predict(loop.make_controller, model, x0, StartupKick(0.0, -30.0, 0.15), 0.01, 30.0, seconds=2.5, touchdowns=2)
    assert p["walked"] and p["touchdowns"] == p["all_touchdowns"] == 2


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_derivatives_through_a_backward_step_match_finite_differences(robot, backend):
    """Through a backward-step touchdown (``backward=True``, the event inside its step): the step's
    ``F_x``, ``F_u`` (the Python reference, or one step of the compiled sweep) and ``dJ/dU`` of a
    problem whose horizon crosses it, each entry within the checker's floor-based tolerance."""
    from nvc_pin.checks.fd import SAFETY
    from nvc_pin.checks.gradients import cost_magnitude, gradient_entry
    from nvc_pin.checks.hybrid import touchdown_point
    from nvc_pin.checks.report import RowBuilder
    from nvc_pin.checks.samples import generator, random_cost
    from nvc_pin.checks.steps import StepCheck, sweep_jacobians
    from nvc_pin.ocp.problem import ControlProblem

    compiled = backend == "compiled"
    if compiled:
        require_native("hybrid_sweeps")
    disc = biped.make_hybrid_discretization(robot, 0.01, backend=backend, backward=True)
    assert disc.uses_native == compiled
    draws = [touchdown_point(disc, True, generator(7, "backward", s)) for s in range(2)]
    for X, _, k in draws:  # the touchdown is a backward step: the new stance toe behind the hip
        stance, _ = biped.feet(robot, X[k + 1])
        assert stance[0] < X[k + 1][0]
    jac = sweep_jacobians(disc) if compiled else disc.step_jacobians
    for row in StepCheck(robot, disc, [(X[k], U[k]) for X, U, k in draws], SAFETY).rows("backward", "", jac):
        assert row.passed and row.ratio < 0.5, row
    row = RowBuilder("dJ/dU", "dJ/dU")
    for s, (X, U, k) in enumerate(draws):
        x0, V = X[k - 2], np.zeros((8, 2))
        V[:3] = U[k - 2 : k + 1]
        prob = ControlProblem(robot, random_cost(robot, generator(7, "cost", s)), 0.08, 0.01, discretization=disc)
        sol = prob.adjoint(x0, V)
        assert len(disc.events) == 1  # the horizon holds the touchdown
        gradient_entry(
            row, s, robot, lambda W, p=prob, x0=x0: p.cost(x0, W), V, sol, cost_magnitude(robot, sol, V), SAFETY
        )
    assert row.row().passed and row.row().ratio < 0.5, row.row()
