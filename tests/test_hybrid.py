"""Hybrid machinery: stance dynamics, plastic impact, guard, event location and the step
Jacobian through an impact, checked against central finite differences on the manifold (through
the checker's differences and floor-based tolerances, :mod:`nvc_pin.checks`)."""

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.checks.fd import SAFETY
from nvc_pin.checks.gradients import cost_magnitude, gradient_entry
from nvc_pin.checks.report import RowBuilder
from nvc_pin.checks.steps import StepCheck, aba_rows, state_map_row
from nvc_pin.dynamics.hybrid import (
    FootGuard,
    HybridDiscretization,
    LeggedHybridSystem,
    PlasticImpact,
    Relabelling,
    StanceDynamics,
    locate_crossing,
)
from nvc_pin.exceptions import FrameNotFound
from nvc_pin.model.robot import Robot
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.systems.biped import model as biped
from tests.conftest import require_native

#: the README's claim for the compiled hybrid loops against the pure-Python path: states bit for
#: bit, Jacobians to JAC_RTOL of their largest entry. Derivatives against central differences go
#: through the checker (nvc_pin.checks): each entry within its floor-based tolerance, and every
#: row at most WELL_BELOW_ONE of it (a difference whose error is all truncation sits at 0.1)
JAC_RTOL = 2e-15
WELL_BELOW_ONE = 0.5


@pytest.fixture(scope="module")
def robot():
    return biped.make_robot()


def _passes(row) -> None:
    """A checker row that passed, well below its tolerance."""
    assert row.passed and row.ratio < WELL_BELOW_ONE, row


def _step_rows(robot, disc, points):
    """``F_x`` and ``F_u`` of ``disc.step_jacobians`` at ``points`` ``(x, u)`` against central differences."""
    return StepCheck(robot, disc, points, SAFETY).rows("hybrid", "(python)", disc.step_jacobians)


def _gradient_row(prob, x0, U):
    """``dJ/dU`` of ``prob`` at ``(x0, U)`` against central differences of ``prob.cost``."""
    sol = prob.adjoint(x0, U)
    row = RowBuilder("dJ/dU", "dJ/dU")
    gradient_entry(row, 0, prob.robot, lambda W: prob.cost(x0, W), U, sol, cost_magnitude(prob.robot, sol, U), SAFETY)
    return row.row()


def _random_states(rng, n):
    for _ in range(n):
        q = np.concatenate([rng.normal(size=2) * 0.2 + [0.0, 1.0], rng.uniform(-0.5, 0.5, 3)])
        yield np.concatenate([q, rng.normal(size=5)])


def _touchdown_state():
    """Mid-swing, stance foot at the origin, hip moving forward: touchdown within ~0.2 s."""
    x = biped.from_paper([0.1, 0.3, 0.05, 0, 0, 1.0, 0.5, 0, 0, 0])
    q1 = x[2]
    x[0], x[1] = np.sin(q1), np.cos(q1)
    x[5], x[6] = np.cos(q1) * x[7], -np.sin(q1) * x[7]
    return x


def _momentum_about(model, data, x, point):
    """Angular momentum about the y axis through ``point`` [kg m^2/s]."""
    q, v = x[: model.nq], x[model.nq :]
    hg = pin.computeCentroidalMomentum(model, data, q, v)
    c = data.com[0]
    L = hg.angular + np.cross(c - point, hg.linear)
    return L[1]


# ------------------------------------------------------------------ stance dynamics
def test_stance_dynamics_derivatives_match_finite_differences(robot):
    """``da/dq``, ``da/dv``, ``da/du`` of the constrained dynamics (``pin.computeConstraintDynamicsDerivatives``)."""
    sd = StanceDynamics(robot.model, robot.actuation, "toe1")
    rng = np.random.default_rng(0)
    points = [(x, rng.normal(size=2) * 10) for x in _random_states(rng, 4)]
    for row in aba_rows(robot, 0, 4, SAFETY, dynamics=sd, points=points, name="stance"):
        _passes(row)
    for x, u in points:
        assert np.allclose(sd.derivatives(x[:5], x[5:], u)[0], sd.acceleration(x[:5], x[5:], u), atol=1e-12)


def test_stance_contact_holds_the_foot(robot):
    """The constrained acceleration leaves the stance foot unaccelerated."""
    model = robot.model
    data = model.createData()
    sd = StanceDynamics(model, robot.actuation, "toe1")
    rng = np.random.default_rng(1)
    fid = model.getFrameId("toe1")
    for x in _random_states(rng, 3):
        q, v = x[:5], x[5:]
        a = sd.acceleration(q, v, rng.normal(size=2))
        pin.forwardKinematics(model, data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert np.abs(acc).max() < 1e-7


def test_standing_at_rest_is_held_by_the_ground_with_the_full_weight(robot):
    sd = StanceDynamics(robot.model, robot.actuation, "toe1")
    x = biped.standing_state()
    a = sd.acceleration(x[:5], x[5:], np.zeros(2))
    f = sd.contact_force()
    assert np.abs(a).max() < 1e-9
    assert f[2] == pytest.approx(35.0 * 9.81, rel=1e-6)
    assert abs(f[0]) < 1e-6


def test_unknown_frame_lists_valid_names(robot):
    with pytest.raises(FrameNotFound, match="toe1"):
        StanceDynamics(robot.model, robot.actuation, "heel")


# ------------------------------------------------------------------ impact map
def test_impact_jacobian_matches_finite_differences(robot):
    """``D Omega`` is the Jacobian of the unregularised impact; the map is computed with a proximal
    ``mu``, so the two differ by O(mu) (next test). At ``mu = 1e-12`` that bias is below the
    differences' floor and the Jacobian must match them entry by entry."""
    imp = PlasticImpact(robot.model, "toe2", mu=1e-12)
    points = list(_random_states(np.random.default_rng(2), 5))
    _passes(state_map_row(robot, "impact", "D Omega", points, imp, imp.jacobian, SAFETY))


def test_impact_jacobian_differs_from_the_regularised_map_by_order_mu(robot):
    """The largest error of ``D Omega`` against the map's central differences scales with the proximal
    ``mu``: 2.8e-7, 2.8e-8 and 2.8e-9 of its largest entry at mu = 1e-8, 1e-9 and the default 1e-10
    (measured), the bias of a Jacobian of the unregularised problem."""
    points = list(_random_states(np.random.default_rng(2), 5))
    errors = {}
    for mu in (1e-8, 1e-9, 1e-10):
        imp = PlasticImpact(robot.model, "toe2", mu=mu)
        errors[mu] = state_map_row(robot, "impact", "D Omega", points, imp, imp.jacobian, SAFETY).largest_error
    assert 8.0 < errors[1e-8] / errors[1e-9] < 12.0 and 8.0 < errors[1e-9] / errors[1e-10] < 12.0, errors
    assert errors[1e-10] < 5e-9, errors  # the default's bias


def test_impact_jacobian_is_the_same_on_repeated_calls(robot):
    """Pinocchio 4.1 keeps ``data.dvc_dq`` between calls; the module clears it."""
    imp = PlasticImpact(robot.model, "toe2")
    rng = np.random.default_rng(3)
    for x in _random_states(rng, 6):
        fresh = PlasticImpact(robot.model, "toe2").jacobian(x)[1]
        assert np.abs(imp.jacobian(x)[1] - fresh).max() < 1e-12


def test_swing_foot_is_at_rest_after_impact(robot):
    model = robot.model
    data = model.createData()
    imp = PlasticImpact(model, "toe2")
    fid = model.getFrameId("toe2")
    rng = np.random.default_rng(4)
    for x in _random_states(rng, 5):
        xp = imp(x)
        assert np.array_equal(xp[:5], x[:5])
        pin.forwardKinematics(model, data, xp[:5], xp[5:])
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        assert np.abs(vel).max() < 1e-7
        assert np.abs(xp[5:] - x[5:]).max() > 1e-3  # it did something


def test_angular_momentum_about_impact_point_is_conserved(robot):
    model = robot.model
    data = model.createData()
    imp = PlasticImpact(model, "toe2")
    guard = FootGuard(model, "toe2", "toe1")
    rng = np.random.default_rng(5)
    for x in _random_states(rng, 5):
        point = guard.feet(x[:5])[0]
        before = _momentum_about(model, data, x, point)
        after = _momentum_about(model, data, imp(x), point)
        assert after == pytest.approx(before, abs=1e-7 * max(1.0, abs(before)))


# ------------------------------------------------------------------ relabelling, guard, events
def test_relabelling_swaps_legs_and_is_an_involution(robot):
    rel = Relabelling(robot.model, [("leg1", "leg2")])
    x = np.arange(10.0)
    y = rel(x)
    assert y.tolist() == [0, 1, 3, 2, 4, 5, 6, 8, 7, 9]
    assert np.array_equal(rel(y), x)
    assert np.array_equal(rel.P @ rel.P, np.eye(10))


def test_locate_crossing_finds_the_root_inside_the_step():
    calls = []

    def g(t):
        calls.append(t)
        return 0.003 - 40.0 * t**2

    s = locate_crossing(g, 0.01, g(0.0), g(0.01))
    assert s == pytest.approx(np.sqrt(0.003 / 40.0), abs=1e-12)
    assert len(calls) < 20


def test_event_is_located_inside_the_step_not_on_the_grid(robot):
    disc = biped.make_hybrid_discretization(robot, 0.01)
    x = _touchdown_state()
    X = disc.rollout(x, np.zeros((40, 2)))
    assert len(disc.events) == 1
    k, s = disc.events[0]
    assert 1e-4 < s < 0.01 - 1e-4
    # the pre-impact state of that step is on the guard to well below 1e-6 s of motion
    xm = disc.flow.step(X[k], np.zeros(2), s)
    assert abs(disc.system.guard.value(xm)) < 1e-10
    # after the impact the model's stance foot (toe1) is the one that landed
    st = disc.system.guard.feet(X[k + 1][:5])[1]
    sw_before = disc.system.guard.feet(xm[:5])[0]
    assert np.allclose(st, sw_before, atol=0.02)


def test_guard_ignores_scuffing_at_mid_stance(robot):
    """Swing foot behind or beside the stance foot, dipping through the ground: no impact."""
    disc = biped.make_hybrid_discretization(robot, 0.01)
    guard = disc.system.guard
    for lead_angle in (0.0, -0.03, 0.1):  # q2: swing toe beside / 3 cm ahead (< min_lead) / 10 cm behind
        x = np.zeros(10)
        x[2], x[3] = 0.0, lead_angle  # paper: theta_s = 0, swing leg near vertical
        x[1] = np.cos(lead_angle) + 1e-4  # swing foot just above the ground...
        x[6] = -0.05  # ...and moving down through it
        x[0] = 0.0
        assert guard.value(x) > 0
        xn = disc.step(x, np.zeros(2))
        assert guard.value(xn) < 0  # it did cross
        assert disc.events == []
        assert np.array_equal(xn, disc.flow.step(x, np.zeros(2), disc.dt))  # the smooth step: no impact, no swap
        assert xn[3] == pytest.approx(lead_angle, abs=1e-2)
        disc.events = []
    # the same crossing with the swing foot well ahead is a touchdown
    x = np.zeros(10)
    x[3] = -0.3  # swing toe 0.3 m ahead of the hip
    x[1] = np.cos(0.3) + 1e-4
    x[6] = -0.05
    disc.step(x, np.zeros(2))
    assert len(disc.events) == 1


def _discretization(robot, backend, **kw):
    """The biped's discretization on the compiled path (``backend="compiled"``, skipped when it does
    not load) or on the pure-Python path; asserts that the path asked for is the one in use."""
    if backend == "compiled":
        require_native("hybrid_sweeps")
    disc = biped.make_hybrid_discretization(robot, **kw, backend=backend)
    assert disc.uses_native is (backend == "compiled")
    return disc


def _relative_error(a, b):
    """``max |a - b|`` over ``max(1, max |b|)``."""
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


# ------------------------------------------------------------------ step Jacobians and gradient
@pytest.mark.parametrize("stance", ["contact", "pinned"])
def test_step_jacobian_through_impact_matches_finite_differences(robot, stance):
    backend = "python" if stance == "pinned" else "auto"  # the pinned stance's Python twin
    disc = biped.make_hybrid_discretization(robot, 0.01, backend=backend, stance=stance)
    X = disc.rollout(_touchdown_state(), np.zeros((40, 2))).copy()
    k, _ = disc.events[0]
    rng = np.random.default_rng(6)
    points = [(X[k], rng.normal(size=2)) for _ in range(2)]
    for xk, u in points:
        disc.events = []
        disc.step_jacobians(xk, u)
        assert len(disc.events) == 1  # the step holds the touchdown
    for row in _step_rows(robot, disc, points):
        _passes(row)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_fast_sweeps_equal_the_step_by_step_reference(robot, backend):
    """The whole-horizon sweeps (compiled, or Python) against the Python step-by-step
    ``step_jacobians``: the states bit for bit, the Jacobians to rounding."""
    disc = _discretization(robot, backend, dt=0.01)
    rng = np.random.default_rng(7)
    U = rng.normal(size=(30, 2)) * 3
    x0 = _touchdown_state()
    X, Fx, Fu = (a.copy() for a in disc.rollout_jacobians(x0, U))
    assert len(disc.events) == 1
    Xr = disc.rollout(x0, U).copy()
    assert np.array_equal(X, Xr)
    for k in range(30):
        xn, fx, fu = disc.step_jacobians(X[k], U[k])
        assert np.array_equal(xn, X[k + 1])
        assert _relative_error(fx, Fx[k]) <= JAC_RTOL
        assert _relative_error(fu, Fu[k]) <= JAC_RTOL


@pytest.mark.parametrize("backend", ["compiled", "python"])
@pytest.mark.parametrize("seed", [0, 1])
def test_gradient_over_a_horizon_with_an_impact_matches_finite_differences(robot, seed, backend):
    prob = biped.make_problem(robot, horizon=0.3, discretization=_discretization(robot, backend))
    rng = np.random.default_rng(seed)
    U = rng.normal(size=(30, 2)) * 3
    x0 = _touchdown_state()
    _passes(_gradient_row(prob, x0, U))
    assert len(prob.discretization.events) >= 1
    assert prob.value_and_gradient(x0, U)[0] == pytest.approx(prob.cost(x0, U), rel=1e-12)


def test_gradient_without_the_event_time_term_would_be_wrong(robot):
    """The guard-time (saltation) term matters: dropping it changes the gradient visibly."""
    prob = biped.make_problem(robot, horizon=0.3)
    disc = prob.discretization
    rng = np.random.default_rng(0)
    U = rng.normal(size=(30, 2)) * 3
    x0 = _touchdown_state()
    _, g = prob.value_and_gradient(x0, U)
    X, Fx, Fu = disc.rollout_jacobians(x0, U)
    k, s = disc.events[0]
    # the Jacobian of the impact step with the event time frozen
    xm, F1x, F1u, _ = disc.flow.jacobians(X[k], U[k], s)
    xp, DD = disc.system.reset_jacobian(xm)
    _, F2x, F2u, _ = disc.flow.jacobians(xp, U[k], 0.01 - s)
    Fx = Fx.copy()
    Fu = Fu.copy()
    Fx[k] = F2x @ DD @ F1x
    Fu[k] = F2x @ DD @ F1u + F2u
    _, Gx, _ = prob.cost_model.total_and_gradients(X, U, prob.dt)
    rho = Gx[-1]
    g_wrong = np.zeros_like(U)
    for j in range(29, -1, -1):
        g_wrong[j] = Fu[j].T @ rho
        rho = Fx[j].T @ rho + Gx[j]
    assert np.abs(g_wrong - g).max() > 1e-2 * np.abs(g).max()


def test_substepped_step_jacobian_through_impact_matches_finite_differences(robot):
    disc = biped.make_hybrid_discretization(robot, 0.01, substeps=2)
    X = disc.rollout(_touchdown_state(), np.zeros((40, 2))).copy()
    assert len(disc.events) == 1
    k, s = disc.events[0]
    assert 0.0 < s < 0.01
    for row in _step_rows(robot, disc, [(X[k], np.array([2.0, -3.0]))]):
        _passes(row)


def test_rk4_plant_agrees_with_the_euler_model_to_first_order(robot):
    """Same hybrid system, two integrators: the touchdown happens at nearly the same time."""
    U = np.zeros((40, 2))
    x = _touchdown_state()
    e = biped.make_hybrid_discretization(robot, 0.01)
    r = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    e.rollout(x, U)
    r.rollout(x, U)
    te = [k * 0.01 + s for k, s in e.events]
    tr = [k * 0.01 + s for k, s in r.events]
    assert len(te) == len(tr) == 1
    assert abs(te[0] - tr[0]) < 0.01


def test_continuous_joints_take_the_manifold_path():
    """The same biped with continuous (cos, sin) joints: nq = 8 != nv = 5, so the sweeps go
    through pin.integrate; the gradient through an impact still matches finite differences."""
    text = open(biped.URDF_PATH, encoding="utf-8").read().replace('type="revolute"', 'type="continuous"')
    rb = biped.make_robot()
    robot = Robot.from_urdf_string(text, actuation=rb.actuation, u_min=-30, u_max=30)
    assert robot.nq == 8 and robot.nv == 5
    system = LeggedHybridSystem(robot.model, robot.actuation, "toe1", "toe2", [("leg1", "leg2")])
    disc = HybridDiscretization(robot, 0.01, system)
    x5 = _touchdown_state()
    q = np.concatenate([x5[:2], np.ravel([[np.cos(a), np.sin(a)] for a in x5[2:5]])])
    x0 = np.concatenate([q, x5[5:]])
    xg = np.concatenate([[0, 1], np.ravel([[np.cos(a), np.sin(a)] for a in (0.4, -0.4, 0.17)]), np.zeros(5)])
    prob = ControlProblem(
        robot, QuadraticCost(robot, [0, 0, 10, 350, 350, 0, 0, 0, 0, 0], xg), 0.3, 0.01, discretization=disc
    )
    rng = np.random.default_rng(3)
    U = rng.normal(size=(30, 2)) * 3
    _passes(_gradient_row(prob, x0, U))
    assert len(disc.events) == 1
    # and the trajectory equals the revolute model's
    Xr = biped.make_hybrid_discretization(rb, 0.01).rollout(x5, U).copy()
    Xc = disc.rollout(x0, U)
    angles = np.arctan2(Xc[:, [3, 5, 7]], Xc[:, [2, 4, 6]])
    assert np.abs(angles - Xr[:, 2:5]).max() < 1e-9


# ------------------------------------------------------------------ compiled path (nvc_pin/backends/native)
def _native_pair(robot, **kw):
    """The same hybrid map with the compiled loops and with the pure-Python path."""
    return _discretization(robot, "compiled", dt=0.01, **kw), _discretization(robot, "python", dt=0.01, **kw)


def test_compiled_sweeps_equal_the_python_path_through_an_impact(robot):
    fast, slow = _native_pair(robot)
    rng = np.random.default_rng(11)
    x0 = _touchdown_state()
    for U in (np.zeros((70, 2)), rng.normal(size=(70, 2)) * 3):
        Xf = fast.rollout(x0, U).copy()
        ev_f = list(fast.events)
        Xs = slow.rollout(x0, U).copy()
        assert len(ev_f) >= 1 and ev_f == slow.events  # the same steps and event times, bit for bit
        assert np.array_equal(Xf, Xs)
        Xf, Fxf, Fuf = (a.copy() for a in fast.rollout_jacobians(x0, U))
        assert fast.events == ev_f
        Xs, Fxs, Fus = slow.rollout_jacobians(x0, U)
        assert np.array_equal(Xf, Xs)
        assert _relative_error(Fxf, Fxs) <= JAC_RTOL
        assert _relative_error(Fuf, Fus) <= JAC_RTOL
        k = ev_f[0][0]
        assert np.abs(Fxf[k] - np.eye(10)).max() > 0.1  # the impact step's Jacobian is not a smooth one
        xm_f, xp_f = fast.last_impact
        xm_s, xp_s = slow.last_impact
        assert np.array_equal(xm_f, xm_s) and np.array_equal(xp_f, xp_s)


def test_compiled_sweeps_ignore_scuffing_like_the_python_path(robot):
    """A crossing that is not armed (swing foot beside the stance foot) leaves the step smooth."""
    fast, slow = _native_pair(robot)
    x = np.zeros(10)
    x[1] = 1.0 + 1e-4
    x[6] = -0.05
    U = np.zeros((5, 2))
    Xf = fast.rollout(x, U).copy()
    Xs = slow.rollout(x, U)
    assert fast.system.guard.value(Xf[1]) < 0 < fast.system.guard.value(Xf[0])  # it did cross
    assert fast.events == slow.events == []
    assert np.array_equal(Xf, Xs)


@pytest.mark.parametrize("scheme,substeps", [("rk4", 2), ("euler", 1), ("euler", 3)])
def test_compiled_plant_step_equals_the_python_path(robot, scheme, substeps):
    fast, slow = _native_pair(robot, scheme=scheme, substeps=substeps)
    fast.record_contact_force = slow.record_contact_force = True
    rng = np.random.default_rng(12)
    xf = xs = _touchdown_state()
    n_events = 0
    for _ in range(40):
        u = rng.normal(size=2) * 3
        fast.events, slow.events = [], []
        xf, xs = fast.step(xf, u), slow.step(xs, u)
        assert np.array_equal(xf, xs)
        assert fast.events == slow.events
        n_events += len(fast.events)
        assert np.array_equal(fast.contact_force, slow.contact_force)
    assert n_events >= 1


def test_compiled_plant_leaves_external_forces_to_the_python_path(robot):
    fast, slow = _native_pair(robot, scheme="rk4", substeps=2)
    for d in (fast, slow):
        d.system.stance.tau_ext = lambda q: np.array([0.0, 0.0, 0.0, 0.0, 5.0])
    x = _touchdown_state()
    assert np.array_equal(fast.step(x, np.zeros(2)), slow.step(x, np.zeros(2)))  # a push takes the Python step
    free = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    assert np.abs(free.step(x, np.zeros(2)) - fast.step(x, np.zeros(2))).max() > 1e-6  # the push acted


def test_compiled_sweeps_reject_bad_shapes(robot):
    fast, _ = _native_pair(robot)
    with pytest.raises(ValueError, match="shapes"):
        fast._hybrid.rollout(np.zeros((10, 5)), np.zeros((10, 10)))
    with pytest.raises(ValueError, match="shapes"):
        fast._hybrid.sweep(np.zeros((10, 5)), np.zeros((11, 10)), np.zeros((100, 10)), np.zeros((99, 2)))
    with pytest.raises(ValueError, match="shapes"):
        fast._hybrid.step(np.zeros(9), np.zeros(5), 1, False)
