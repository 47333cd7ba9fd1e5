"""The compiled legged discretization (:class:`~nvc_pin.systems.legged.compiled.CompiledContactEuler`,
module ``legged_steps``) against its Python twin :class:`ScheduledContactEuler`: open and pre-stabilised
rollouts, contact forces, step and force Jacobians on a trot horizon with touchdowns and swings
(solo12 and go1, fixed seeds), stale anchors, diverging plans, one controller update; and the threaded
sweep against the one-thread sweep and the batched manifold differences against Pinocchio's (bit for bit)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.backends import native
from nvc_pin.model.manifold import StateManifold
from nvc_pin.systems.legged import LeggedSettings, load_legged, make_legged_controller
from nvc_pin.systems.legged.compiled import CompiledContactEuler, CompiledManifold, make_contact_euler
from nvc_pin.systems.legged.discretization import ScheduledContactEuler

pytestmark = pytest.mark.skipif(native.load("legged_steps") is None,
                                reason=f"legged_steps not built: {native.status('legged_steps')['reason']}")

ROBOTS = ["solo12", "go1"]
TOL = 1e-12
#: a trot horizon of 50 steps of 10 ms (the trot task's), from a time with touchdowns inside
N, DT, T0 = 50, 0.01, 0.37
#: open-loop steps (a random plan without feedback goes unstable later), past both touchdowns (knots 6, 31)
N_OPEN = 35


def rel_err(a, b) -> float:
    """The largest difference, relative to the largest entry (at least 1)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max())) if b.size else 0.0


def random_state(legged, rng, scale=0.1):
    """The standing state with a random base turn, joint offsets and velocities."""
    model = legged.robot.model
    dq = np.zeros(model.nv)
    dq[3:] = scale * rng.normal(size=model.nv - 3)
    q = pin.integrate(model, legged.x_stand[: model.nq], dq)
    return np.concatenate([q, scale * rng.normal(size=model.nv)])


@pytest.fixture(scope="module", params=ROBOTS)
def legged(request):
    return load_legged(request.param, 0.02)


def controllers(legged, task="trot"):
    """The same trot controller on the Python path and on the compiled loops (``"auto"``: NVC's update
    itself stays in Python on a legged problem)."""
    s = LeggedSettings(horizon=N * DT, dt=DT, double=0.3, height=0.35 * float(legged.x_stand[2]), speed=0.3,
                       feedback_weight=3.0)
    return (make_legged_controller(legged, task, s, backend="python"),
            make_legged_controller(legged, task, s, backend="auto"))


def started(legged, seed, t0=T0):
    """Both discretizations and costs started at ``t0`` from one random state; ``(py, cc, x0, rng)``."""
    py, cc = controllers(legged)
    rng = np.random.default_rng(seed)
    x0 = random_state(legged, rng)
    for c in (py, cc):
        c.problem.discretization.start(t0, x0)
        c.problem.cost_model.start(x0)
    return py, cc, x0, rng


def plan(legged, cost, rng, spread=0.05, steps=N_OPEN):
    """The reference torques of the first ``steps`` steps plus uniform noise of ``spread`` times the limits."""
    U = cost.U_ref[:steps]
    return U + spread * legged.torque_limit * rng.uniform(-1, 1, U.shape)


def test_backends_pick_the_twins(legged):
    py, cc = controllers(legged)
    assert type(py.problem.discretization) is ScheduledContactEuler
    assert isinstance(cc.problem.discretization, CompiledContactEuler)
    assert cc.feedback.compiled and not py.feedback.compiled
    d = py.problem.discretization
    assert type(make_contact_euler(legged.robot, DT, d.modes, d.schedule, "python")) is ScheduledContactEuler


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_horizon_has_touchdowns_and_swings(legged, seed):
    _, cc, _, _ = started(legged, seed)
    s = cc.problem.discretization.schedule
    assert s.touchdown.sum() >= 2 and (~s.down).any() and s.down.all(axis=1).any()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_open_rollout_and_forces_match(legged, seed):
    py, cc, x0, rng = started(legged, seed)
    U = plan(legged, py.problem.cost_model, rng)
    dp, dc = py.problem.discretization, cc.problem.discretization
    Xp, Xc = dp.rollout(x0, U).copy(), dc.rollout(x0, U).copy()
    assert np.isfinite(Xp).all() and rel_err(Xc, Xp) < TOL
    Fp, Fc = dp.trajectory_forces(Xp, U), dc.trajectory_forces(Xc, U)
    assert np.abs(Fp).max() > 1.0 and rel_err(Fc, Fp) < TOL
    for k in (0, 13, N_OPEN - 1):
        assert rel_err(dc.forces_at(k, Xc[k], U[k]), dp.forces_at(k, Xp[k], U[k])) < TOL


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_feedback_rollout_matches(legged, seed):
    py, cc, x0, rng = started(legged, seed)
    cost = py.problem.cost_model
    for c in (py, cc):
        c.feedback.track(cost.X_ref, cost.U_ref, *py.reference_jacobians())
    cc.feedback.K[:] = py.feedback.K  # the Riccati passes (numpy, compiled) agree to rounding only
    V = plan(legged, cost, rng, 0.3, N)
    V[::5, 0] = 2.0 * legged.torque_limit[0]  # some inputs clip
    Xp, Up, Sp = py.feedback.rollout(x0, V)
    Xc, Uc, Sc = cc.feedback.rollout(x0, V)
    assert np.isfinite(Xp).all() and 0 < Sp.sum() < Sp.size
    assert rel_err(Xc, Xp) < TOL and rel_err(Uc, Up) < TOL and np.array_equal(Sc, Sp)
    # the steps are the Python twin's: its open rollout of the compiled controls lands on the same states
    assert rel_err(py.problem.discretization.rollout(x0, Uc), Xc) < TOL
    dp, dc = py.problem.discretization, cc.problem.discretization
    assert rel_err(dc.trajectory_forces(Xc, Uc), dp.trajectory_forces(Xp, Up)) < TOL
    assert abs(cc.feedback.cost(x0, V).J - py.feedback.cost(x0, V).J) <= TOL * abs(py.feedback.cost(x0, V).J)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_and_force_jacobians_match(legged, seed):
    py, cc, x0, rng = started(legged, seed)
    U = plan(legged, py.problem.cost_model, rng)
    dp, dc = py.problem.discretization, cc.problem.discretization
    Xp, Fxp, Fup = (a.copy() for a in dp.rollout_jacobians(x0, U))
    Xc, Fxc, Fuc = dc.rollout_jacobians(x0, U)
    assert rel_err(Xc, Xp) < TOL and rel_err(Fxc, Fxp) < TOL and rel_err(Fuc, Fup) < TOL
    knots = list(range(N_OPEN))
    for got, want in zip(dc.trajectory_force_jacobians(Xc, U, knots), dp.trajectory_force_jacobians(Xp, U, knots)):
        assert got[3] == want[3]
        for a, b in zip(got[:3], want[:3]):
            assert a.shape == b.shape and rel_err(a, b) < TOL


def test_force_jacobians_along_a_rollout_are_reused_by_the_costates(legged):
    _, cc, x0, rng = started(legged, 3)
    dc = cc.problem.discretization
    U = plan(legged, cc.problem.cost_model, rng)
    X = dc.rollout(x0, U).copy()
    dc.trajectory_force_jacobians(X, U, [5])
    Xj, Fx, _ = dc.rollout_jacobians(x0, U)
    assert np.array_equal(Xj, X)  # the sweep at the given X recognised it as the rollout of U
    assert Fx is dc.rollout_jacobians(x0, U)[1]


def test_new_anchors_reach_the_compiled_steps(legged):
    py, cc, x0, rng = started(legged, 4)
    U = plan(legged, py.problem.cost_model, rng)
    dp, dc = py.problem.discretization, cc.problem.discretization
    dc.rollout(x0, U)
    lifted = np.array([True, False, False, True])
    for d in (dp, dc):
        d.modes.anchors[:, 2] += 0.003  # the anchors and the gains move between two rollouts
        d.modes.anchored[:] = lifted
        d.modes.anchor_refresh()
    assert rel_err(dc.rollout(x0, U), dp.rollout(x0, U)) < TOL
    Xp, Fxp, _ = (a.copy() for a in dp.rollout_jacobians(x0, U))
    Xc, Fxc, _ = dc.rollout_jacobians(x0, U)
    assert rel_err(Xc, Xp) < TOL and rel_err(Fxc, Fxp) < TOL


def test_a_diverging_plan_ends_non_finite_in_both(legged):
    py, cc, x0, rng = started(legged, 5)
    cost = py.problem.cost_model
    U = plan(legged, cost, rng, 1e8, N)
    dp, dc = py.problem.discretization, cc.problem.discretization
    with np.errstate(all="ignore"):
        Xp, Xc = dp.rollout(x0, U).copy(), dc.rollout(x0, U).copy()
        assert not np.isfinite(Xp).all() and not np.isfinite(Xc).all()
        assert not np.isfinite(dc.rollout_jacobians(x0, U)[0]).all()
        for c in (py, cc):
            c.feedback.track(cost.X_ref, cost.U_ref, *py.reference_jacobians())
            lo, hi = c.feedback.u_min, c.feedback.u_max
            c.feedback.u_min, c.feedback.u_max = -np.full_like(lo, 1e12), np.full_like(hi, 1e12)
            assert c.feedback.cost(x0, U).J == float("inf")
            c.feedback.u_min, c.feedback.u_max = lo, hi


def test_one_controller_update_matches(legged):
    py, cc = controllers(legged)
    x0 = random_state(legged, np.random.default_rng(6), 0.05)
    up, uc = py(T0, x0), cc(T0, x0)
    assert py.last_info.status == cc.last_info.status
    assert rel_err(uc, up) < 1e-9 and rel_err(cc.plan, py.plan) < 1e-9


# ------------------------------------------------------------ threaded sweep, batched differences
def sweep_at(dc, X, U, threads, chain=False):
    """``LeggedSteps.sweep`` along ``(X, U)`` on ``threads`` threads: ``(X, Fx, Fu, F, Lx, Lu, same)`` (new
    arrays; X is written when ``chain``), and the knots each thread took."""
    N, nu = U.shape
    n, nc = 2 * dc.model.nv, 3 * dc.modes.nfeet
    steps = dc._steps
    steps.set_threads(threads)
    X = np.array(X, dtype=float)
    out = [np.full((N * n, n), np.nan), np.full((N * n, nu), np.nan), np.full((N, nc), np.nan),
           np.full((N * nc, n), np.nan), np.full((N * nc, nu), np.nan)]
    same = steps.sweep(np.ascontiguousarray(U, dtype=float), X, *out, chain)
    return (X, *out, same), list(steps.last_shares)


def assert_threads_change_nothing(dc, X, U, threads=(2, 3), tries=3):
    """The sweep on each of ``threads`` equals the one-thread sweep bit for bit, ``tries`` times (which
    knots a thread takes beyond its first, knot t of thread t, depends on timing); the latter's results."""
    want, shares = sweep_at(dc, X, U, 1)
    assert shares == [U.shape[0]]
    assert all(np.isfinite(a).all() for a in want[1:6])
    for t in threads:
        for _ in range(tries):
            got, shares = sweep_at(dc, X, U, t)
            assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want))
            assert len(shares) == t and sum(shares) == U.shape[0] and min(shares) >= 1
    return want


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_threaded_sweep_is_the_sequential_one_bit_for_bit(legged, seed):
    _, cc, x0, rng = started(legged, seed)
    dc, cost = cc.problem.discretization, cc.problem.cost_model
    assert dc.threads == 2 and dc._steps.threads == 2  # the default
    U = plan(legged, cost, rng)
    X = dc.rollout(x0, U).copy()
    assert dc.schedule.touchdown[: N_OPEN].sum() >= 2  # touchdown knots inside
    assert assert_threads_change_nothing(dc, X, U)[-1] is True  # X is the rollout of U
    # at given states off the rollout (the reference with noise), all N knots: not the rollout
    Xr = cost.X_ref[: N + 1] + 1e-3 * rng.normal(size=cost.X_ref[: N + 1].shape)
    assert assert_threads_change_nothing(dc, Xr, cost.U_ref[:N])[-1] is False
    # a chained sweep stays on the calling thread: the same with any setting
    want, _ = sweep_at(dc, X[:1].repeat(N_OPEN + 1, 0), U, 1, chain=True)
    got, shares = sweep_at(dc, X[:1].repeat(N_OPEN + 1, 0), U, 2, chain=True)
    assert shares == [N_OPEN] and all(np.array_equal(a, b) for a, b in zip(got, want))
    assert np.array_equal(want[0], X)


def test_threaded_sweep_with_every_contact_set_and_touchdowns(legged):
    """A schedule made by hand through all 16 contact sets, the air (ABA) too, with a touchdown at the
    first knot of every set with feet down (from the air as well), at random states near the stand."""
    _, cc, _, rng = started(legged, 7)
    dc, cost = cc.problem.discretization, cc.problem.cost_model
    for m in range(16):
        dc.modes.mode(tuple(bool(m & (1 << i)) for i in range(4)))
    for key, ws in dc.modes.workspaces():
        dc._steps.set_mode(sum(1 << i for i, d in enumerate(key) if d), ws.cmodels, ws.cdatas, ws.data)
    masks = [m for m in range(16) for _ in range(3)] + [15, 15, 15]  # N+1 = 51 knots
    touchdown = [k % 3 == 0 and m != 0 for k, m in enumerate(masks)]
    dc._steps.set_schedule(masks, touchdown)
    X = np.array([random_state(legged, rng) for _ in range(N + 1)])
    want = assert_threads_change_nothing(dc, X, cost.U_ref[:N])
    assert want[-1] is False
    F = want[3]
    assert np.all(F[:3] == 0.0) and np.abs(F[3:]).max() > 1.0  # the air's knots have no forces, the others do


def test_threaded_sweep_sees_new_anchors(legged):
    _, cc, x0, rng = started(legged, 8)
    dc, cost = cc.problem.discretization, cc.problem.cost_model
    U = plan(legged, cost, rng)
    X = dc.rollout(x0, U).copy()
    before = assert_threads_change_nothing(dc, X, U)  # the copies of every mode's data exist now
    modes = dc.modes
    x1 = random_state(legged, rng)
    modes.anchor(x1[: dc.model.nq], [True, False, True, True], ground=0.01)  # other anchors, gains
    after = assert_threads_change_nothing(dc, X, U)
    assert not np.array_equal(after[1], before[1])  # the new anchors moved the Jacobians
    modes.anchors[:, :2] += 0.02
    modes.anchored[:] = True
    modes.anchor_refresh()
    again = assert_threads_change_nothing(dc, X, U)
    assert not np.array_equal(again[1], after[1])


def test_set_threads_takes_a_positive_count(legged):
    _, cc, _, _ = started(legged, 0)
    dc = cc.problem.discretization
    dc.threads = 3
    assert dc.threads == 3 and dc._steps.threads == 3
    for bad in (0, -1):
        with pytest.raises(ValueError, match="set_threads"):
            dc.threads = bad
    assert dc.threads == 3


def free_flyer_states(legged, rng, K=40):
    """K pairs of states (K, nx): random ones, and each moved by pin.integrate along a random tangent
    (base translation and turn of up to about a radian, joints, velocities)."""
    model = legged.robot.model
    A = np.array([random_state(legged, rng, 0.5) for _ in range(K)])
    B = np.array([np.concatenate([pin.integrate(model, a[: model.nq], rng.normal(size=model.nv)),
                                  a[model.nq:] + rng.normal(size=model.nv)]) for a in A])
    return A, B


def test_differences_are_pinocchios_bit_for_bit(legged):
    _, cc, _, _ = started(legged, 0)
    dc, model = cc.problem.discretization, legged.robot.model
    nq, nv = model.nq, model.nv
    A, B = free_flyer_states(legged, np.random.default_rng(11))
    E = dc.differences(A, B)
    want = np.array([np.concatenate([pin.difference(model, a[:nq], b[:nq]), b[nq:] - a[nq:]]) for a, b in zip(A, B)])
    assert E.shape == (len(A), 2 * nv) and np.array_equal(E, want)
    J = dc.difference_jacobians(A, B)
    want = np.array([pin.dDifference(model, a[:nq], b[:nq], pin.ARG1) for a, b in zip(A, B)])
    assert J.shape == (len(A), nv, nv) and np.array_equal(J, want)
    assert not np.array_equal(J[0], np.eye(nv))  # the base's turn makes them differ from the identity
    assert dc.differences(A[:0], B[:0]).shape == (0, 2 * nv)


def test_differences_refuse_wrong_shapes(legged):
    _, cc, _, _ = started(legged, 0)
    dc, nv = cc.problem.discretization, legged.robot.model.nv
    A, B = free_flyer_states(legged, np.random.default_rng(12), 3)
    for f, name in ((dc.differences, "differences"), (dc.difference_jacobians, "difference_jacobians")):
        for a, b in ((A, B[:, :-1]), (A[:, :-1], B[:, :-1]), (A[:2], B), (A[0], B[0])):
            with pytest.raises(ValueError, match=f"{name}: .*must be \\(K, nq\\+nv\\)"):
                f(a, b)
    with pytest.raises(ValueError, match=r"differences: E must be \(K, 2nv\)"):
        dc._steps.differences(A, B, np.empty((3, 2 * nv - 1)))
    with pytest.raises(ValueError, match=r"difference_jacobians: J must be \(K\*nv, nv\)"):
        dc._steps.difference_jacobians(A, B, np.empty((2 * nv, nv)))


def test_the_compiled_manifold_is_the_python_one_bit_for_bit(legged):
    """The legged cost and the costates take their batched differences from the discretization's
    manifold: compiled, it gives the Python manifold's numbers exactly."""
    cp, cc, _, _ = started(legged, 0)
    py, co = cp.problem.discretization.manifold, cc.problem.discretization.manifold
    assert isinstance(co, CompiledManifold) and type(py) is StateManifold
    assert cc.problem.cost_model.manifold is co and cp.problem.cost_model.manifold is py
    A, B = free_flyer_states(legged, np.random.default_rng(13))
    assert np.array_equal(co.differences(A, B), py.differences(A, B))
    assert np.array_equal(co.configuration_difference_jacobians(A, B), py.configuration_difference_jacobians(A, B))
    J = co.difference_jacobians(A, B)
    assert np.array_equal(J, py.difference_jacobians(A, B))
    nv = legged.robot.model.nv
    assert np.array_equal(J[:, nv:, nv:], np.broadcast_to(np.eye(nv), (len(A), nv, nv)))
    assert np.array_equal(J[:, nv:, :nv], np.zeros((len(A), nv, nv)))
