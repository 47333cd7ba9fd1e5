"""Legged robots: contact and impulse derivatives, the scheduled step, the horizon gradient through
touchdowns, the free-flyer feedback rollout's gradient (central differences on the manifold, solo12
and go1, fixed seeds), the gait, and a short stand on MuJoCo."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.exceptions import InvalidParameter, RobotNotFound
from nvc_pin.model.manifold import StateManifold
from nvc_pin.systems.legged import LeggedSettings, load_legged, make_legged_controller
from nvc_pin.systems.legged.contact import ContactModes
from nvc_pin.systems.legged.gait import HorizonSchedule, make_gait

ROBOTS = ["solo12", "go1"]
H = 1e-6


def random_state(legged, rng, scale=0.3):
    """The standing state with a random base turn, joint offsets and velocities."""
    model = legged.robot.model
    q = legged.x_stand[: model.nq].copy()
    dq = np.zeros(model.nv)
    dq[3:] = scale * rng.normal(size=model.nv - 3)
    q = pin.integrate(model, q, dq)
    return np.concatenate([q, scale * rng.normal(size=model.nv)])


def fd_jacobian(f, x, man, out_dim=None, h=H):
    """Central differences of ``f`` on the state manifold: columns d f / d dx_i."""
    n = 2 * man.nv
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        fp, fm = f(man.integrate(x, e)), f(man.integrate(x, -e))
        cols.append((fp - fm) / (2 * h))
    return np.array(cols).T


def rel_err(a, b):
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


@pytest.fixture(scope="module", params=ROBOTS)
def legged(request):
    return load_legged(request.param, 0.02)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stance_derivatives_match_central_differences_with_baumgarte(legged, seed):
    rng = np.random.default_rng(seed)
    robot = legged.robot
    model, nq, nv = robot.model, robot.nq, robot.nv
    modes = ContactModes(model, robot.actuation, legged.foot_ids, kp=100.0, kd=20.0)
    x = random_state(legged, rng)
    modes.anchor(x[:nq], [True] * 4)
    modes.anchors += 0.01 * rng.normal(size=modes.anchors.shape)  # off the anchor: K_p acts
    modes.anchor_refresh()
    tau = robot.actuation @ rng.normal(size=robot.nu)
    man = StateManifold(robot)
    for down in [(True,) * 4, (True, False, False, True), (False, True, True, False)]:
        sd = modes.derivatives(x[:nq], x[nq:], tau, down)

        def acc(y, down=down):
            return modes.acceleration(y[:nq], y[nq:], tau, down)

        def lam(y, down=down):
            modes.acceleration(y[:nq], y[nq:], tau, down)
            return modes.forces(down)[np.array(down)].reshape(-1)

        A = fd_jacobian(acc, x, man)
        assert rel_err(np.hstack([sd.da_dq, sd.da_dv]), A) < 1e-6
        L = fd_jacobian(lam, x, man)
        assert rel_err(np.hstack([sd.dlam_dq, sd.dlam_dv]), L) < 1e-6
        # da/dtau by differences in tau
        e = np.zeros(nv)
        e[8] = H
        d_tau = (modes.acceleration(x[:nq], x[nq:], tau + e, down) - modes.acceleration(x[:nq], x[nq:], tau - e, down))
        assert rel_err(sd.da_dtau[:, 8], d_tau / (2 * H)) < 1e-6


@pytest.mark.parametrize("seed", [0, 1])
def test_touchdown_impulse_and_its_derivatives(legged, seed):
    rng = np.random.default_rng(seed)
    robot = legged.robot
    model, nq = robot.model, robot.nq
    modes = ContactModes(model, robot.actuation, legged.foot_ids)
    x = random_state(legged, rng, 0.5)
    man = StateManifold(robot)
    down = (True, False, False, True)
    vp, dq, dv = modes.impulse_derivatives(x[:nq], x[nq:], down)
    data = model.createData()
    pin.forwardKinematics(model, data, x[:nq], vp)
    for i in (0, 3):  # a plastic impact: the feet that land leave with zero velocity
        fid = legged.foot_ids[i]
        assert np.linalg.norm(pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear) < 1e-9
    D = fd_jacobian(lambda y: modes.impulse(y[:nq], y[nq:], down), x, man)
    assert rel_err(np.hstack([dq, dv]), D) < 1e-6
    # again at another state on the same workspace (Pinocchio 4.1 keeps part of the last call's derivative)
    y = random_state(legged, rng, 0.5)
    _, dq2, dv2 = modes.impulse_derivatives(y[:nq], y[nq:], down)
    D2 = fd_jacobian(lambda z: modes.impulse(z[:nq], z[nq:], down), y, man)
    assert rel_err(np.hstack([dq2, dv2]), D2) < 1e-6


def scheduled(legged, task="trot", t0=0.18, N=12, dt=0.02):
    c = make_legged_controller(legged, task, LeggedSettings(horizon=N * dt, dt=dt, speed=0.2))
    return c


def test_scheduled_step_jacobian_at_a_touchdown(legged):
    c = scheduled(legged)
    disc = c.problem.discretization
    x = random_state(legged, np.random.default_rng(3), 0.2)
    disc.start(0.18, x)
    k = int(np.flatnonzero(disc.schedule.touchdown)[0])
    man = c.problem.cost_model.manifold
    u = legged.torque_limit * 0.3 * np.random.default_rng(4).uniform(-1, 1, legged.robot.nu)
    xn, Fx, Fu = disc.step_jacobians_at(k, x, u)
    F = fd_jacobian(lambda y: man.difference(xn, disc.step_at(k, y, u)), x, man)
    assert rel_err(Fx, F) < 1e-6
    cols = []
    for j in range(legged.robot.nu):
        e = np.zeros(legged.robot.nu)
        e[j] = H
        cols.append((man.difference(xn, disc.step_at(k, x, u + e)) - man.difference(xn, disc.step_at(k, x, u - e))) / (2 * H))
    assert rel_err(Fu, np.array(cols).T) < 1e-6


def horizon_gradient(problem, x0, U):
    """``dJ/dU`` of the open rollout by the discrete adjoint on the scheduled step."""
    disc, cost = problem.discretization, problem.cost_model
    X = disc.rollout(x0, U).copy()
    J, Gx, Gu = cost.total_and_gradients(X, U, problem.dt)
    _, Fx, Fu = disc.rollout_jacobians(x0, U)
    rho = Gx[-1].copy()
    g = np.empty_like(U)
    for k in range(U.shape[0] - 1, -1, -1):
        g[k] = Fu[k].T @ rho + Gu[k]
        rho = Fx[k].T @ rho + Gx[k]
    return J, g


def test_horizon_gradient_through_touchdowns_with_every_cost_term(legged):
    c = scheduled(legged)
    p = c.problem
    disc, cost = p.discretization, p.cost_model
    x0 = legged.x_stand.copy()
    disc.start(0.18, x0)
    cost.start(x0)
    assert disc.schedule.touchdown.any() and (~disc.schedule.down).any()
    rng = np.random.default_rng(5)
    U = cost.U_ref + 0.2 * legged.torque_limit * rng.uniform(-1, 1, cost.U_ref.shape)
    # make a force term act: tight friction cone
    cost.weights.mu = 0.05
    X = disc.rollout(x0, U).copy()
    assert cost._force_terms(X, U, p.dt, None, None) > 0
    J, g = horizon_gradient(p, x0, U)
    for k, j in [(0, 1), (3, 5), (7, 11), (11, 2)]:
        Up, Um = U.copy(), U.copy()
        Up[k, j] += H
        Um[k, j] -= H
        fd = (cost.total(disc.rollout(x0, Up).copy(), Up, p.dt) - cost.total(disc.rollout(x0, Um).copy(), Um, p.dt)) / (2 * H)
        assert abs(fd - g[k, j]) <= 1e-5 * max(1.0, abs(fd)), (k, j, fd, g[k, j])


def test_feedback_rollout_gradient_on_the_free_flyer(legged):
    c = scheduled(legged, "stand", N=10)
    p = c.problem
    fb = c.feedback
    x0 = random_state(legged, np.random.default_rng(6), 0.05)
    p.discretization.start(0.0, x0)
    p.cost_model.start(x0)
    fb.track(p.cost_model.X_ref, p.cost_model.U_ref, *c.reference_jacobians())
    V = p.cost_model.U_ref + 0.05 * np.random.default_rng(7).normal(size=p.cost_model.U_ref.shape)
    sol, _ = fb.adjoint(x0, V)
    for k, j in [(0, 0), (4, 7), (9, 11)]:
        Vp, Vm = V.copy(), V.copy()
        Vp[k, j] += H
        Vm[k, j] -= H
        fd = (fb.cost(x0, Vp).J - fb.cost(x0, Vm).J) / (2 * H)
        assert abs(fd - sol.gradient[k, j]) <= 1e-5 * max(1.0, abs(fd)), (k, j, fd, sol.gradient[k, j])


def test_gravity_torques_hold_the_standing_robot(legged):
    robot = legged.robot
    modes = ContactModes(robot.model, robot.actuation, legged.foot_ids)
    q = legged.x_stand[: robot.nq]
    # on a diagonal pair only where the centre of mass is above the diagonal (solo12 is symmetric; go1
    # is not, its two-foot reference is the least-squares torque)
    sets = [(True,) * 4] + ([(True, False, False, True)] if legged.name == "solo12" else [])
    for down in sets:
        u, lam = modes.gravity_torques(q, down)
        a = modes.acceleration(q, np.zeros(robot.nv), robot.actuation @ u, down)
        assert np.abs(a).max() < 1e-8
        assert abs(lam[:, 2].sum() - legged.weight) < 1e-6 * legged.weight
        assert np.all(np.abs(u) <= legged.torque_limit)


def test_trot_schedule_swings_diagonal_pairs():
    g = make_gait("trot", period=0.5, double=0.1)
    s = HorizonSchedule(g, 25, 0.02)
    s.start(0.0)
    down = s.down
    assert np.array_equal(down[:, 0], down[:, 3]) and np.array_equal(down[:, 1], down[:, 2])
    assert not np.any(~down[:, 0] & ~down[:, 1])  # never both pairs in the air
    assert s.touchdown[1:].sum() == np.sum(down[1:].any(axis=1) & np.any(down[1:] & ~down[:-1], axis=1))
    assert make_gait("stand").down(3.0).all()


def _phase_one_time(g, t: float) -> np.ndarray:
    """A gait's phases at one time, foot by foot in Python floats (the batched phases' twin)."""
    out = np.full(g.nfeet, -1.0)
    if g.swing <= 0.0 or t < g.start:
        return out
    c = ((t - g.start) / g.period) % 1.0
    for i, lift in enumerate(g.lift):
        s = (c - lift) % 1.0
        if s < g.swing - 1e-12:
            out[i] = s / g.swing
    return out


@pytest.mark.parametrize("start", [0.0, 0.37])
def test_a_gaits_phases_at_many_times_equal_one_time_at_a_time(start):
    g = make_gait("trot", period=0.5, double=0.3, start=start)
    times = np.concatenate([np.linspace(-0.2, 3.0, 641), start + 0.5 * np.arange(6), start + 0.5 * np.arange(6) + 0.075])
    batch = g.phases(times)
    assert np.array_equal(batch, np.array([_phase_one_time(g, t) for t in times]))  # bit for bit
    assert np.array_equal(g.phase(1.234), _phase_one_time(g, 1.234))
    assert (batch >= 0).any() and (batch < 0).any()
    assert np.array_equal(make_gait("stand").phases(times), np.full((times.size, 4), -1.0))

@pytest.mark.parametrize("name", ROBOTS)
def test_a_trot_swing_leaves_and_lands_at_rest_in_the_plane(name):
    """A swing foot's target starts where the foot stood and ends where it lands, with no jump: its
    horizontal speed at lift-off and touchdown is a small part of its peak (a target that jumped to
    the landing point at lift-off asked the leg for tens of rad/s)."""
    from nvc_pin.experiments.legged.setup import task_settings

    legged = load_legged(name, 0.02)
    s = task_settings(legged, "trot", 0.3)
    c = make_legged_controller(legged, "trot", s)
    disc, cost = c.problem.discretization, c.problem.cost_model
    x0 = legged.x_stand.copy()
    t0 = 1.0  # a swing starts within the horizon
    disc.start(t0, x0)
    cost.start(x0)
    T, phase = cost.targets, disc.schedule.phase
    swings = 0
    for i in range(len(legged.feet)):
        air = np.flatnonzero(phase[:, i] >= 0)
        if air.size < 4 or air[0] == 0:
            continue
        first, last = air[0], air[-1]
        if last - first + 1 != air.size or last == len(phase) - 1:
            continue  # a swing cut by the horizon's end
        swings += 1
        stood = legged.foot_positions(cost.X_ref[first - 1, : legged.robot.nq])[i]
        assert np.linalg.norm(T[first, i, :2] - stood[:2]) < 0.1 * np.linalg.norm(T[last, i, :2] - stood[:2])
        speed = np.linalg.norm(np.diff(T[first : last + 1, i, :2], axis=0), axis=1) / s.dt
        assert speed.max() > 0.1  # the foot steps forward [m/s]
        assert speed[0] < 0.4 * speed.max() and speed[-1] < 0.4 * speed.max()
    assert swings >= 2


def test_a_gaits_feedback_gains_are_kept_per_phase_bit_for_bit():
    """The trot's horizons repeat every period: from the second period on the gains come from the
    memo (no Riccati pass), and they equal a fresh Riccati pass along the same reference exactly."""
    from nvc_pin.experiments.legged.setup import task_settings

    legged = load_legged("go1", 0.02)
    s = task_settings(legged, "trot", 0.3).with_(horizon=0.2)
    c = make_legged_controller(legged, "trot", s)
    disc, cost, fb = c.problem.discretization, c.problem.cost_model, c.feedback
    passes = []
    track = fb.track
    fb.track = lambda *a: (passes.append(1), track(*a))
    x = legged.x_stand.copy()
    steps = int(round(2.2 * s.period / s.dt))
    for i in range(steps):
        disc.start(i * s.dt, x)
        cost.start(x)
        c.track_reference()
        kept = fb.K.copy()
        track(cost.X_ref, cost.U_ref, *c.reference_jacobians())
        assert np.array_equal(fb.K, kept)
    assert len(passes) <= steps - s.period / s.dt  # every horizon of the second period on was kept
    with pytest.raises(InvalidParameter, match="K"):
        fb.hold(cost.X_ref, kept[:-1])


def test_bad_input_is_refused():
    with pytest.raises(RobotNotFound, match="solo12"):
        load_legged("ur5")
    with pytest.raises(InvalidParameter, match="gait"):
        make_gait("gallop")
    with pytest.raises(InvalidParameter, match="period"):
        make_gait("trot", period=-1.0)
    with pytest.raises(InvalidParameter, match="task"):
        make_legged_controller(load_legged("solo12"), "jump")
    with pytest.raises(InvalidParameter, match="foot_height"):
        load_legged("solo12", foot_height=-0.1)


def test_real_torque_limits():
    assert np.allclose(load_legged("solo12").torque_limit, 2.7)  # the URDF says 1000 N m
    go1 = load_legged("go1")
    assert go1.torque_source == "urdf" and np.allclose(go1.torque_limit[:3], [23.7, 23.7, 35.55])


def test_solo12_stands_on_mujoco_through_a_push():
    pytest.importorskip("mujoco")
    from nvc_pin.experiments.legged.setup import legged_setup
    from nvc_pin.systems.legged.run import Push, run_legged

    s = legged_setup("solo12", "stand", "mujoco")
    w = s.legged.weight
    run = run_legged(s.legged, s.controller, s.plant, 2.0, pushes=[Push(0.5, (0.2 * w, 0.1 * w, 0.0))])
    assert not run.fell
    rest = run.rest_errors(s.legged, window=0.5)
    assert rest["height"] < 0.01 and rest["tilt"] < 2.0
    assert np.isfinite(run.compute).all() and run.forces[-1, :, 2].sum() == pytest.approx(w, rel=0.05)


def test_legged_command_line(tmp_path, capsys):
    pytest.importorskip("mujoco")
    import json

    from nvc_pin.cli.main import main

    out = tmp_path / "run.json"
    rc = main(["legged", "solo12", "--duration", "0.4", "--push", "0.1,3,0", "--json", str(out), "--quiet"])
    summary = json.loads(out.read_text())
    assert rc == 0 and summary["fell"] is False and summary["pushes"][0]["force"] == [3.0, 0.0, 0.0]
    assert summary["setup"]["robot"]["torque_limit"][0] == 2.7
    assert main(["legged", "solo12", "--push", "1,2"]) == 2  # T,FX,FY needs three numbers
    assert "'1,2': expected T,FX,FY" in capsys.readouterr().err
    assert main(["legged", "ur5"]) == 2  # not a quadruped
    assert "solo12" in capsys.readouterr().err


def test_a_foot_late_to_land_stays_in_the_air_until_it_can():
    from nvc_pin.systems.legged.discretization import LANDING_SPEED

    legged = load_legged("go1", 0.02)
    c = make_legged_controller(legged, "stand", LeggedSettings(late_landing=True))
    disc = c.problem.discretization
    x = legged.x_stand.copy()
    disc.start(0.0, x)
    assert disc.schedule.down.all() and not disc.schedule.touchdown.any()
    # lift the front-left foot 3 cm (its hip and knee), every other foot stays on the ground
    y = x.copy()
    iq = c.problem.cost_model.reference.ik.legs[0][1]
    feet = legged.foot_positions(x[: legged.robot.nq])
    targets = feet.copy()
    targets[0, 2] += 0.03
    y[: legged.robot.nq] = c.problem.cost_model.reference.ik.solve_all(x[: legged.robot.nq], targets)
    assert np.any(y[iq] != x[iq])
    disc.start(0.0, y)
    above = legged.foot_positions(y[: legged.robot.nq])[0, 2] - legged.foot_height
    assert above == pytest.approx(0.03, abs=1e-6)
    steps = int(np.ceil(above / (LANDING_SPEED * disc.dt)))
    assert not disc.schedule.down[:steps, 0].any() and disc.schedule.down[steps:, 0].all()
    assert disc.schedule.down[:, 1:].all()
    assert np.flatnonzero(disc.schedule.touchdown).tolist() == [steps]
    assert not disc.modes.anchored[0] and disc.modes.anchored[1:].all()
    c.problem.cost_model.start(y)
    assert np.allclose(c.problem.cost_model.targets[:steps, 0, 2], legged.foot_height, atol=1e-4)


def test_a_foot_that_landed_early_stays_on_the_ground_until_the_gait_lands_it():
    """Every foot on the ground while the gait has a diagonal pair late in its swing: with early
    landing the model holds those feet down until the gait lands them, with no touchdown impulse."""
    from nvc_pin.experiments.legged.setup import task_settings

    legged = load_legged("go1", 0.02)
    s = task_settings(legged, "trot", 0.3)
    x = legged.x_stand.copy()
    c = make_legged_controller(legged, "trot", s.with_(early_landing=True))
    disc = c.problem.discretization
    gait = HorizonSchedule(disc.schedule.gait, disc.schedule.N, s.dt)
    t0 = next(k * s.dt for k in range(200) if disc.schedule.gait.phase(k * s.dt).max() >= 0.6)
    gait.start(t0)
    swinging = np.flatnonzero(gait.phase[0] >= 0.5)
    assert swinging.size == 2  # a diagonal pair
    expected = gait.down.copy()
    for i in swinging:
        expected[: int(np.argmin(~gait.down[:, i])), i] = True
    disc.start(t0, x)
    assert np.array_equal(disc.schedule.down, expected)
    landing = int(np.argmin(~gait.down[:, swinging[0]]))
    assert gait.touchdown[landing] and not disc.schedule.touchdown[landing]
    assert disc.modes.anchored.all()
    off = make_legged_controller(legged, "trot", s.with_(early_landing=False)).problem.discretization
    off.start(t0, x)
    assert np.array_equal(off.schedule.down, gait.down)  # off: the gait's schedule


def test_the_recording_draws_contact_forces_and_foot_targets(tmp_path):
    pytest.importorskip("mujoco")
    from nvc_pin.cli.main import main

    html = tmp_path / "stand.html"
    assert main(["legged", "solo12", "--duration", "0.2", "--html", str(html), "--quiet"]) == 0
    from test_viz import html_commands

    anims = [c for c in html_commands(html.read_text()) if isinstance(c, dict) and c.get("type") == "set_animation"]
    clips = {a["path"] for a in anims[0]["animations"]}
    for i in range(4):  # one arrow (contact force) and one sphere (target) per foot, animated
        assert f"/meshcat/markers/force{i}/shaft" in clips and f"/meshcat/markers/target{i}" in clips
