"""The reach of any fixed-base arm (nvc_pin.systems.reach): settings chosen from the model, typed errors, the
terminal policy at the shift, closed-loop reaches on plants that are not the controller's model,
and ``nvc-pin urdf --sweep-goals``.

Closed loops here use Pinocchio's compiled sweeps (``generated=False``) so that no test waits for a
model's generated step to compile.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from nvc_pin import Robot, reach_problem, simulate
from nvc_pin.cli.main import main
from nvc_pin.control import NVC
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.model.catalogue import arm_structure, example_robot_urdf, fixed_base_arms
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.reach import (
    JointLimitError,
    bounded_joints,
    offset_goal,
    random_goals,
    reach_outcome,
    run_reach,
    start_posture,
)
from nvc_pin.systems.reach.settings import REACH_NVC


def planar_arm(wrist_length: float = 0.2, wrist_mass: float = 0.5, effort: float = 50.0) -> str:
    """URDF of three rods on pitch joints, standing up at q = 0; the wrist rod is ``wrist_length`` long."""
    def link(name, length, mass):
        i = mass * length**2 / 12
        return (f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
                f'<inertia ixx="{i}" iyy="{i}" izz="{mass * 1e-4}" ixy="0" ixz="0" iyz="0"/></inertial></link>')

    def joint(name, parent, child, z):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="0 0 {z}"/><axis xyz="0 1 0"/>'
                f'<limit lower="-2.5" upper="2.5" effort="{effort}" velocity="5"/></joint>')

    return ('<robot name="planar_arm"><link name="base"/>' + link("l1", 0.3, 2.0) + link("l2", 0.3, 1.0)
            + link("l3", wrist_length, wrist_mass) + joint("j1", "base", "l1", 0.0) + joint("j2", "l1", "l2", 0.3)
            + joint("j3", "l2", "l3", 0.3) + "</robot>")


def settings_of(urdf: str):
    robot = Robot.from_urdf_string(urdf)
    q0 = start_posture(robot)
    return reach_problem(robot, offset_goal(robot, q0), q0, generated=False)


@pytest.fixture(scope="module")
def ur5():
    return Robot.from_example_robot_data("ur5", load_visuals=False)


# ------------------------------------------------------------------- defaults from the model
def test_a_shorter_wrist_gives_a_faster_mode_and_a_smaller_step():
    long, short = settings_of(planar_arm(0.3)).settings, settings_of(planar_arm(0.01)).settings
    # a 1 cm rod standing up has a gravity mode near sqrt(1.5 g / L) ~ 38 rad/s; a 30 cm one ~ 7 rad/s
    assert short.fastest_mode > 2.5 * long.fastest_mode
    assert short.dt < long.dt
    for s in (long, short):
        assert s.fastest_mode * s.dt <= 0.14 + 1e-12
        assert s.horizon / s.dt == pytest.approx(round(s.horizon / s.dt))


def test_a_lighter_wrist_pays_more_per_newton_metre_and_keeps_the_bandwidth():
    heavy, light = settings_of(planar_arm(wrist_mass=0.5)), settings_of(planar_arm(wrist_mass=0.05))
    R_heavy, R_light = heavy.problem.cost_model.R_u, light.problem.cost_model.R_u
    assert R_light[2, 2] > 10 * R_heavy[2, 2]  # torques priced as the accelerations they cause
    W_heavy, W_light = heavy.settings.nvc.feedback_weight, light.settings.nvc.feedback_weight
    assert W_light[2] > 10 * W_heavy[2]
    assert light.settings.bandwidth == heavy.settings.bandwidth == 4.0


def test_weak_actuators_lower_the_bandwidth_and_say_which():
    strong, weak = settings_of(planar_arm(effort=50.0)).settings, settings_of(planar_arm(effort=8.0)).settings
    assert strong.bandwidth == 4.0 and strong.bandwidth_limit == ""
    assert weak.bandwidth < strong.bandwidth and "effort limit of j" in weak.bandwidth_limit
    for s in (strong, weak):  # T = 2 / omega within [0.25, 0.5] s
        assert s.horizon == pytest.approx(min(max(2 / s.bandwidth, 0.25), 0.5), abs=s.dt / 2)
    assert "lowered by the effort limit" in weak.describe()


def test_describe_and_the_weights(ur5):
    reach = reach_problem(ur5, offset_goal(ur5, start_posture(ur5)), generated=False)
    s, c = reach.settings, reach.problem.cost_model
    text = s.describe()
    for fragment in ("bandwidth omega = 4 rad/s", f"dt = {s.dt * 1e3:g} ms", "fastest mode", "horizon T",
                     "feedback rollout", "gamma = 0.1"):
        assert fragment in text
    np.testing.assert_allclose(np.diag(c.Q), np.r_[np.ones(6), np.full(6, 2 / 16)])
    np.testing.assert_allclose(c.u_ref, s.u_goal)
    assert np.all(np.linalg.eigvalsh(c.P) > 0) and np.all(np.linalg.eigvalsh(c.R_u) > 0)
    # NVC's settings: the reach's defaults with R and the gains' weight from the weights, and what the controller gets
    assert s.nvc == REACH_NVC.replace(R=c.R_u, feedback_weight=s.nvc.feedback_weight)
    assert (s.nvc.gamma, s.nvc.k, s.nvc.iterations, s.nvc.max_backtracks, s.nvc.gain_every) == (0.1, 0.5, 3, 25, 10)
    assert reach.controller().settings == s.nvc and reach.controller(gamma=0.2).settings == s.nvc.replace(gamma=0.2)
    d = json.loads(json.dumps(s.as_dict()))
    assert d["nvc"]["R"] == c.R_u.tolist() and d["nvc"]["feedback_weight"] == np.asarray(s.nvc.feedback_weight).tolist()
    assert d["nvc"]["gamma"] == 0.1 and "gamma" not in d


def test_the_reach_cost_is_a_quadratic_cost_of_u_minus_u_ref_plus_the_wall(ur5):
    reach = reach_problem(ur5, offset_goal(ur5, start_posture(ur5)), generated=False)
    c, dt, N = reach.problem.cost_model, reach.problem.dt, reach.problem.N
    rng = np.random.default_rng(5)
    X = np.tile(reach.x_goal, (N + 1, 1)) + 0.5 * rng.standard_normal((N + 1, ur5.nx))
    X[3, 2] = 3.3  # elbow_joint past its wall (limit pi, wall 0.025 inside)
    U = 20 * rng.standard_normal((N, ur5.nu))
    ref = QuadraticCost(ur5, c.Q, c.x_goal, P=c.P, R_u=c.R_u)
    J_ref, Gx_ref, Gu_ref = ref.total_and_gradients(X, U - c.u_ref, dt)
    over = X[:, 2] - (ur5.model.upperPositionLimit[2] - 0.025)
    assert over[3] > 0 and np.count_nonzero(over > 0) == 1
    J_ref += dt * 0.5 * c.limit_weight * over[3] ** 2
    Gx_ref[3, 2] += dt * c.limit_weight * over[3]
    J, Gx, Gu = c.total_and_gradients(X, U, dt)
    assert J == pytest.approx(J_ref, rel=1e-12) and c.total(X, U, dt) == pytest.approx(J_ref, rel=1e-12)
    np.testing.assert_allclose(Gx, Gx_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Gu, Gu_ref, rtol=1e-12, atol=1e-12)
    h = 1e-3  # J is quadratic in U and, within one piece of the wall, in X: central differences are exact
    for k, i in ((0, 1), (7, 4)):
        dU = np.zeros_like(U)
        dU[k, i] = h
        assert (c.total(X, U + dU, dt) - c.total(X, U - dU, dt)) / (2 * h) == pytest.approx(Gu[k, i], rel=1e-7)
    for k, i in ((3, 2), (9, 7)):  # the wall, a velocity
        dX = np.zeros_like(X)
        dX[k, i] = h
        assert (c.total(X + dX, U, dt) - c.total(X - dX, U, dt)) / (2 * h) == pytest.approx(Gx[k, i], rel=1e-7)


# ------------------------------------------------------------------------------ typed errors
def test_a_goal_outside_the_limits_names_the_joint_and_its_limits(ur5):
    panda = Robot.from_example_robot_data("panda", load_visuals=False)
    goal = start_posture(panda)
    goal[3] = 0.5  # panda_joint4 lies in [-3.0718, -0.0698]
    with pytest.raises(JointLimitError, match=r"panda_joint4.*-3\.0718.*-0\.0698") as err:
        reach_problem(panda, goal)
    assert (err.value.joint, err.value.value) == ("panda_joint4", 0.5)
    assert isinstance(err.value, InvalidParameter)
    with pytest.raises(JointLimitError, match="start_q"):
        reach_problem(ur5, np.zeros(6), {"elbow_joint": 4.0})


def test_cli_reports_a_goal_outside_the_limits_in_one_line(capsys):
    assert main(["urdf", "z1", "--goal-q", "0,0,0.5,0,0,0,0", "--quiet"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--goal-q['joint3'] = 0.5" in err[0] and "[-2.87979, 0]" in err[0], err


def test_a_joint_actuated_twice_is_an_error(ur5):
    with pytest.raises(InvalidParameter, match=r"'elbow_joint' is given 2 times"):
        Robot.from_example_robot_data("ur5", ["elbow_joint", "wrist_1_joint", "elbow_joint"], load_visuals=False)
    with pytest.raises(InvalidParameter, match="actuated_joints"):
        Robot.from_urdf_string(planar_arm(), ["j1", "j1"])
    assert Robot.from_urdf_string(planar_arm(), ["j1", "j3"]).nu == 2


def test_goals_the_arm_cannot_hold_and_robots_without_a_fixed_base():
    underactuated = Robot.from_urdf_string(planar_arm(), ["j1", "j2"])
    with pytest.raises(InvalidParameter, match="unactuated joint 'j3'"):
        reach_problem(underactuated, [0.4, 0.4, 0.4], generated=False)
    with pytest.raises(InvalidParameter, match="effort limits hold.*'j1'"):
        settings_of(planar_arm(effort=2.0))
    solo = Robot.from_example_robot_data("solo12", load_visuals=False)
    with pytest.raises(InvalidParameter, match="fixed-base arm"):
        reach_problem(solo, solo.neutral_state()[: solo.nq])


# ------------------------------------------------------------------------ goals and the arms
def test_goals_stay_inside_the_limits_and_move_every_joint():
    panda = Robot.from_example_robot_data("panda", load_visuals=False)
    q0 = start_posture(panda)
    assert -3.0718 < q0[3] < -0.0698  # neutral 0 is outside the elbow's range
    goals = np.vstack([offset_goal(panda, q0, 0.4)[None], random_goals(panda, q0, 50, seed=3)])
    for b in bounded_joints(panda):
        assert np.all(goals[:, b.idx_q] >= b.lower + b.margin - 1e-12)
        assert np.all(goals[:, b.idx_q] <= b.upper - b.margin + 1e-12)
    step = np.abs(goals[0] - q0)
    np.testing.assert_allclose(step[:7], 0.4)  # the prismatic fingers move as far as their 4 cm allow
    assert np.all(step[7:] > 0.02)
    np.testing.assert_array_equal(random_goals(panda, q0, 5, seed=3), goals[1:6])


def test_the_arms_of_example_robot_data():
    names = dict(fixed_base_arms())
    for arm in ("ur3", "ur5", "ur10", "panda", "z1", "kinova", "talos_arm", "xarm7", "so100", "finger_edu"):
        assert arm in names
    for other in ("solo12", "talos", "hyq", "anymal", "double_pendulum", "hextilt"):
        assert other not in names
    assert arm_structure(example_robot_urdf("hextilt")[0]).is_arm  # a serial arm, under a drone: left out by name
    assert not arm_structure(example_robot_urdf("talos")[0]).is_arm


def test_every_arm_loads_in_mujoco_and_falls_as_pinocchio_says():
    mujoco = pytest.importorskip("mujoco")
    from nvc_pin.sim.plants import ModelPlant, MujocoPlant

    for name, path in fixed_base_arms():
        robot = Robot.from_urdf(path, load_visuals=False, name=name)  # package:// meshes: MuJoCo drops them
        plant, ref = MujocoPlant(path, robot, 0.01), ModelPlant(robot, 0.01, "rk4", 10)
        x = np.concatenate([offset_goal(robot, start_posture(robot), 0.3), np.zeros(robot.nv)])
        plant.reset(x)
        xm, xr = x, x
        for _ in range(10):  # 0.1 s of free fall under gravity, no torque
            xm, xr = plant.step(xm, np.zeros(robot.nu)), ref.step(xr, np.zeros(robot.nu))
        assert plant.model.ngeom == 0 and plant.model.nmesh == 0, name
        # MuJoCo gives the massless links on fixed joints 1e-9 kg m^2: ~1e-5 relative on xarm7's 1.4e-4 wrist
        np.testing.assert_allclose(xm, xr, rtol=1e-4, atol=1e-6, err_msg=name)
    assert mujoco.__version__


# ---------------------------------------------------------------------- the terminal policy
def test_the_shift_appends_the_terminal_policy(ur5):
    reach = reach_problem(ur5, offset_goal(ur5, start_posture(ur5)), generated=False)
    ctl = reach.controller()
    policy = ctl.feedback.terminal_policy
    assert type(ctl) is NVC and policy is not None
    ctl(0.0, reach.x_start)
    x_end = ctl.feedback.Xbar[-1].copy()
    ctl.shift()
    c = reach.problem.cost_model
    u = np.clip(policy.u_goal + policy.K_goal @ c.manifold.difference(c.x_goal, x_end), ctl.u_min, ctl.u_max)
    np.testing.assert_allclose(ctl.plan[-1], u, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ctl.feedback.K[-1], policy.K_goal)
    np.testing.assert_allclose(ctl.feedback.Xbar[-1], reach.problem.discretization.step(x_end, u), atol=1e-12)
    with pytest.raises(InvalidParameter, match=r"terminal_policy.*rollout='open'"):
        reach.controller(rollout="open")
    with pytest.raises(InvalidParameter, match=r"u_goal.*6 finite numbers"):
        reach.controller(u_goal=np.zeros(5))
    with pytest.raises(InvalidParameter, match=r"K_goal.*\(6, 12\)"):
        reach.controller(K_goal=np.zeros((6, 11)))


def test_without_the_terminal_policy_the_tail_drifts_and_the_arm_stalls(ur5):
    reach = reach_problem(ur5, offset_goal(ur5, start_posture(ur5)), generated=False)
    plain = {k: v for k, v in reach.controller_kwargs.items() if k not in ("u_goal", "K_goal")}
    plant = make_plant("rk4", ur5, reach.problem.dt)
    copy_last = reach_outcome(simulate(NVC(reach.problem, **plain), reach.x_start, 2.5, plant=plant), reach.x_goal)
    with_policy = reach_outcome(simulate(reach.controller(), reach.x_start, 2.5, plant=plant), reach.x_goal)
    assert not copy_last.reached and copy_last.final_position_error > 0.01, copy_last
    assert with_policy.reached and with_policy.final_position_error < 1e-3, with_policy


# ------------------------------------------------------------------------------ closed loops
@pytest.mark.parametrize("arm, plant", [("finger_edu", "rk4"), ("ur5", "rk4"), ("so101", "mujoco")])
def test_an_arm_reaches_its_goal_on_a_plant_that_is_not_its_model(arm, plant):
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    robot = Robot.from_example_robot_data(arm, load_visuals=False)
    q0 = start_posture(robot)
    run = run_reach(robot, offset_goal(robot, q0, 0.4), q0, duration=2.5, plant=plant, generated=False)
    o = run.outcome
    assert o.reached and o.time_to_goal < 2.0, o
    assert o.final_position_error < 1e-3 and o.max_limit_violation == 0.0
    assert run.summary()["plant"]["kind"] == plant


def test_a_goal_next_to_a_limit_is_held_inside_it():
    robot = Robot.from_example_robot_data("so101", load_visuals=False)
    q0 = start_posture(robot)
    goal = q0.copy()
    b = next(j for j in bounded_joints(robot) if j.name == "elbow_flex")
    goal[b.idx_q] = b.upper - b.margin  # 0.6 rad of travel towards the limit, stopping 0.05 rad short
    o = run_reach(robot, goal, q0, duration=2.5, generated=False).outcome
    assert o.reached and o.max_limit_violation == 0.0, o


def test_sweep_goals_writes_its_json(tmp_path):
    out = tmp_path / "sweep.json"
    rc = main(["urdf", "finger_edu", "--sweep-goals", "2", "--seed", "7", "--duration", "2.5", "--no-generated",
               "--json", str(out), "--quiet"])
    s = json.loads(out.read_text())
    assert (s["count"], s["seed"], s["plant"], len(s["runs"])) == (2, 7, "rk4", 2)
    assert rc == 0 and s["reached"] == 2 and s["fraction_reached"] == 1.0
    assert 0 < s["time_to_goal"]["median"] <= s["time_to_goal"]["max"] < 2.5
    assert s["final_position_error_max"] < 0.02 and set(s["compute_ms_per_step"]) == {"median", "p90"}
    robot = Robot.from_example_robot_data("finger_edu", load_visuals=False)
    np.testing.assert_allclose([r["goal"] for r in s["runs"]], random_goals(robot, start_posture(robot), 2, seed=7))


def test_the_limit_wall_checks_its_arguments(ur5):
    from nvc_pin.exceptions import ShapeError
    from nvc_pin.ocp.limit_wall import LimitWall

    with pytest.raises(InvalidParameter, match="idx_q"):
        LimitWall(ur5, [ur5.nq], [0], [0.0], [1.0], 1.0)
    with pytest.raises(InvalidParameter, match="idx_v"):
        LimitWall(ur5, [0, 1], [0], [0.0, 0.0], [1.0, 1.0], 1.0)
    with pytest.raises(InvalidParameter, match="lower"):
        LimitWall(ur5, [0], [0], [1.0], [0.0], 1.0)
    with pytest.raises(InvalidParameter, match="weight"):
        LimitWall(ur5, [0], [0], [0.0], [1.0], -1.0)
    with pytest.raises(ShapeError):
        LimitWall(ur5, [0], [0], [0.0, 0.1], [1.0], 1.0)
    with pytest.raises(InvalidParameter, match="wall"):
        QuadraticCost(ur5, 1.0, wall="joint limits")
    wall = LimitWall(ur5, [1], [1], [-0.5], [0.5], 4.0)
    X = np.zeros((3, ur5.nx))
    X[:, 1] = [0.0, 0.75, -1.0]  # inside, 0.25 past the upper bound, 0.5 past the lower one
    c, g = wall.evaluate(X)
    np.testing.assert_allclose(c, [0.0, 0.5 * 4.0 * 0.25**2, 0.5 * 4.0 * 0.5**2])
    np.testing.assert_allclose(g[:, 0], [0.0, 4.0 * 0.25, -4.0 * 0.5])
    cost = QuadraticCost(ur5, 0.0, wall=wall)
    assert cost.total(X, np.zeros((2, ur5.nu)), 0.1) == pytest.approx(0.1 * c.sum(), rel=1e-14)


def test_the_cli_default_goal_is_the_offset_goal(tmp_path):
    """``nvc-pin urdf ur5`` without ``--goal-q`` moves every joint 0.4 rad and reaches it (not a goal
    equal to the start, which is reached at 0 s)."""
    out = tmp_path / "ur5.json"
    assert main(["urdf", "ur5", "--duration", "3", "--json", str(out), "--quiet"]) == 0
    r = json.loads(out.read_text())
    assert r["reached"] and 0.5 < r["time_to_goal"] < 3.0
