"""The biped's stance as a chain pinned at the stance toe (nvc_pin.systems.biped.pinned) has the
dynamics of the floating model under the stance contact: Pinocchio's ABA on the chain against
``pin.constraintDynamics`` (the reference twin), on random stance states, with the torso's mass
scaled too; and the state maps are each other's inverse.

``PinnedStance`` (the stance of the controller's model) then: its acceleration and contact force equal
the contact solve's; its derivatives equal central differences of its own map anywhere and the contact
solve's derivatives along the contact manifold; and the hybrid discretization on it (Python, and
compiled with the chain's generated code or with Pinocchio's ABA) has exact gradients through a
touchdown (its step Jacobian through one: tests/test_hybrid.py, both stances) and agrees with the contact-solve discretization."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.dynamics.hybrid.contact import StanceDynamics
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.systems.biped import model as biped
from nvc_pin.systems.biped.pinned import (
    PinnedStance,
    floating_acceleration,
    from_pinned,
    pinned_forces,
    pinned_stance_model,
    to_pinned,
)
from tests.conftest import require_native
from tests.test_hybrid import JAC_RTOL, _gradient_row, _passes, _relative_error, _touchdown_state


def _stance_states(rng, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random stance states (the toe at a random ground point) and torques."""
    out = []
    for _ in range(count):
        q_p, v_p = rng.normal(0.0, 0.4, 3), rng.normal(0.0, 1.5, 3)
        toe = np.array([rng.uniform(-2.0, 2.0), 0.0])
        out.append((from_pinned(q_p, v_p, toe), rng.uniform(-30.0, 30.0, 2)))
    return out


@pytest.mark.parametrize("torso_scale", [1.0, 0.9, 1.1])
def test_the_pinned_chain_has_the_constrained_dynamics(torso_scale):
    robot = biped.make_robot()
    if torso_scale != 1.0:
        i = robot.model.getJointId("torso")
        robot.model.inertias[i] = pin.Inertia(torso_scale * robot.model.inertias[i].mass, robot.model.inertias[i].lever,
                                              torso_scale * robot.model.inertias[i].inertia)
    stance = StanceDynamics(robot.model, robot.actuation, biped.STANCE_FRAME)
    chain = pinned_stance_model(robot)
    data = chain.createData()
    assert (chain.nq, chain.nv) == (3, 3)
    worst = 0.0
    for x, u in _stance_states(np.random.default_rng(4), 12):
        a = stance.acceleration(x[:5], x[5:], u)
        q_p, v_p = to_pinned(x)
        a_p = pin.aba(chain, data, q_p, v_p, pinned_forces(robot.actuation @ u))
        worst = max(worst, np.abs(floating_acceleration(q_p, v_p, a_p) - a).max() / (1.0 + np.abs(a).max()))
    # the contact solve is proximal (mu = 1e-9, 10 iterations: 1e-13 accuracy target)
    assert worst <= 1e-11, worst


def test_the_state_maps_invert_each_other():
    rng = np.random.default_rng(9)
    for x, _ in _stance_states(rng, 5):
        q_p, v_p = to_pinned(x)
        toe = biped.feet(biped.make_robot(), x)[0][[0, 2]]
        np.testing.assert_allclose(from_pinned(q_p, v_p, toe), x, rtol=0, atol=1e-14)
        assert abs(toe[1]) <= 1e-14  # the stance toe on the ground


def test_the_pinned_chain_needs_the_biped():
    from nvc_pin import Robot

    with pytest.raises(InvalidParameter, match="robot"):
        pinned_stance_model(Robot.from_urdf(biped.project_urdf("cartpole")))


def _scaled_robot(torso_scale: float):
    robot = biped.make_robot()
    if torso_scale != 1.0:
        i = robot.model.getJointId("torso")
        robot.model.inertias[i] = pin.Inertia(torso_scale * robot.model.inertias[i].mass, robot.model.inertias[i].lever,
                                              torso_scale * robot.model.inertias[i].inertia)
    return robot


@pytest.mark.parametrize("torso_scale", [1.0, 1.1])
def test_pinned_stance_has_the_contact_solve_acceleration_and_force(torso_scale):
    robot = _scaled_robot(torso_scale)
    pinned = PinnedStance(robot)
    contact = StanceDynamics(robot.model, robot.actuation, biped.STANCE_FRAME)
    rng = np.random.default_rng(21)
    for i, (x, u) in enumerate(_stance_states(rng, 8)):
        hold = None if i % 2 == 0 else rng.normal(0.0, 20.0, 5)  # a push on the slides and the angles too
        pinned.tau_hold = contact.tau_hold = hold
        a_c, f_c = contact.acceleration(x[:5], x[5:], u), contact.contact_force()
        a_p, f_p = pinned.acceleration(x[:5], x[5:], u), pinned.contact_force()
        assert _relative_error(a_p, a_c) <= 1e-11
        assert _relative_error(f_p, f_c) <= 1e-11
        assert _relative_error(pinned.derivatives(x[:5], x[5:], u)[0], a_c) <= 1e-11


def _central(f, x, eps):
    cols = []
    for j in range(x.size):
        d = np.zeros(x.size)
        d[j] = eps
        cols.append((f(x + d) - f(x - d)) / (2 * eps))
    return np.stack(cols, axis=1)


def test_pinned_stance_derivatives_match_central_differences():
    """Anywhere, on or off the contact manifold (the map reads the angles and their rates only)."""
    robot = biped.make_robot()
    pinned = PinnedStance(robot)
    rng = np.random.default_rng(22)
    pinned.tau_hold = rng.normal(0.0, 10.0, 5)
    for x, u in _stance_states(rng, 4):
        x = x + rng.normal(0.0, 0.2, 10)  # off the manifold as well
        q, v = x[:5], x[5:]
        a, dq, dv, du = pinned.derivatives(q, v, u)
        eps = 1e-6
        fd_q = _central(lambda y, v=v, u=u: pinned.acceleration(y, v, u), q, eps)
        fd_v = _central(lambda y, q=q, u=u: pinned.acceleration(q, y, u), v, eps)
        fd_u = _central(lambda y, q=q, v=v: pinned.acceleration(q, v, y), u, eps)
        # central differences: truncation eps^2 |a'''| and rounding 1e-16 |a| / eps, both below 1e-8
        for J, fd in ((dq, fd_q), (dv, fd_v), (du, fd_u)):
            assert _relative_error(J, fd) <= 1e-8
        assert np.all(dq[:, :2] == 0) and np.all(dv[:, :2] == 0)  # the hip's slides do not enter


def test_pinned_stance_derivatives_are_the_contact_solves_along_the_contact():
    """Moved along the contact manifold (the state of a perturbed chain, the toe kept), both maps'
    derivatives give the same change of the acceleration."""
    robot = biped.make_robot()
    pinned = PinnedStance(robot)
    contact = StanceDynamics(robot.model, robot.actuation, biped.STANCE_FRAME)
    rng = np.random.default_rng(23)
    for _ in range(4):
        q_p, v_p, toe = rng.normal(0.0, 0.4, 3), rng.normal(0.0, 1.5, 3), np.array([rng.uniform(-1, 1), 0.0])
        u = rng.uniform(-30.0, 30.0, 2)
        x = from_pinned(q_p, v_p, toe)
        dq_p, dv_p = rng.normal(size=3), rng.normal(size=3)
        eps = 1e-7
        plus = from_pinned(q_p + eps * dq_p, v_p + eps * dv_p, toe)
        minus = from_pinned(q_p - eps * dq_p, v_p - eps * dv_p, toe)
        dx = (plus - minus) / (2 * eps)
        _, Pq, Pv, _ = pinned.derivatives(x[:5], x[5:], u)
        _, Cq, Cv, _ = contact.derivatives(x[:5], x[5:], u)
        along_p = Pq @ dx[:5] + Pv @ dx[5:]
        along_c = Cq @ dx[:5] + Cv @ dx[5:]
        # dx from differences (1e-9 relative) and the contact solve's proximal accuracy
        assert _relative_error(along_p, along_c) <= 1e-7


@pytest.fixture(scope="module")
def robot():
    return biped.make_robot()


def _pinned(robot, backend, **kw):
    if backend == "compiled":
        require_native("hybrid_sweeps")
    disc = biped.make_hybrid_discretization(robot, **kw, backend=backend, stance="pinned")
    assert disc.uses_native is (backend == "compiled")
    if backend == "compiled" and disc.open_update is not None:
        assert disc.open_update.planar_feet()  # the compiled guard on the feet in closed form
    return disc


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_pinned_gradient_over_a_horizon_with_an_impact_matches_finite_differences(robot, backend):
    prob = biped.make_problem(robot, horizon=0.3, discretization=_pinned(robot, backend, dt=0.01))
    U = np.random.default_rng(1).normal(size=(30, 2)) * 3
    x0 = _touchdown_state()
    _passes(_gradient_row(prob, x0, U))
    assert len(prob.discretization.events) >= 1


#: the compiled pinned stance runs the chain's generated code (its own rounding of ABA); over the
#: 70 steps of a walk with a touchdown, the states and Jacobians then differ from the Python twin's
#: by rounding (measured below 1e-14 of their largest entries): two orders of margin
GENERATED_RTOL = 1e-12


@pytest.mark.parametrize("generated", [True, False])
def test_compiled_pinned_sweeps_equal_the_python_path_through_an_impact(robot, generated, monkeypatch):
    """With the chain's generated step and Jacobian, and with Pinocchio's ABA from C++ (when the
    generated code is not there): the same events, states and Jacobians as the Python twin."""
    if generated:
        require_native("codegen")
    else:
        from nvc_pin.dynamics.hybrid import compiled_sweeps

        monkeypatch.setattr(compiled_sweeps, "generated_step", lambda model, flat: None)
    fast, slow = _pinned(robot, "compiled", dt=0.01), _pinned(robot, "python", dt=0.01)
    tol = GENERATED_RTOL if generated else JAC_RTOL
    x0 = _touchdown_state()
    for U in (np.zeros((70, 2)), np.random.default_rng(11).normal(size=(70, 2)) * 3):
        Xf = fast.rollout(x0, U).copy()
        ev_f = list(fast.events)
        Xs = slow.rollout(x0, U).copy()
        assert len(ev_f) >= 1 and [k for k, _ in ev_f] == [k for k, _ in slow.events]
        assert np.allclose([s for _, s in ev_f], [s for _, s in slow.events], rtol=0, atol=1e-12)
        assert _relative_error(Xf, Xs) <= tol
        Xf, Fxf, Fuf = (a.copy() for a in fast.rollout_jacobians(x0, U))
        Xs, Fxs, Fus = slow.rollout_jacobians(x0, U)
        assert _relative_error(Xf, Xs) <= tol
        assert _relative_error(Fxf, Fxs) <= max(tol, JAC_RTOL)
        assert _relative_error(Fuf, Fus) <= max(tol, JAC_RTOL)


def test_pinned_and_contact_discretizations_walk_the_same(robot):
    """The same hybrid model two ways: over 0.7 s with a touchdown the states agree closely (the
    step maps differ off the contact manifold only, which Euler leaves by O(dt^2) per step)."""
    pinned = biped.make_hybrid_discretization(robot, 0.01, stance="pinned")
    contact = biped.make_hybrid_discretization(robot, 0.01)
    U = np.random.default_rng(5).normal(size=(70, 2)) * 3
    Xp = pinned.rollout(_touchdown_state(), U).copy()
    Xc = contact.rollout(_touchdown_state(), U).copy()
    assert len(pinned.events) >= 1
    assert [k for k, _ in pinned.events] == [k for k, _ in contact.events]
    assert np.abs(Xp - Xc).max() <= 1e-6, np.abs(Xp - Xc).max()


def test_pinned_stance_is_refused_for_another_robot_and_a_bad_name():
    from nvc_pin import Robot

    with pytest.raises(InvalidParameter, match="robot"):
        PinnedStance(Robot.from_urdf(biped.project_urdf("cartpole")))
    with pytest.raises(InvalidParameter, match="stance"):
        biped.make_system(biped.make_robot(), stance="pin")
