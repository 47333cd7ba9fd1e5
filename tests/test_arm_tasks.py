"""Arm tool tasks (nvc_pin.ocp.frame_cost, nvc_pin.systems.arm): the frame cost's gradient against central
differences on the manifold and its compiled twin, its Gauss-Newton model, the targets, the inverse
kinematics, typed errors, closed loops on MuJoCo with the feedback law at 1 kHz, and the command line.

Closed loops here use Pinocchio's compiled sweeps (``generated=False``) so that no test waits for a
model's generated step to compile.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin import Robot
from nvc_pin.backends.choice import compiled_module
from nvc_pin.cli.main import main
from nvc_pin.exceptions import FrameNotFound, InvalidParameter, NonFiniteError, ShapeError
from nvc_pin.ocp.frame_cost import FramePoseCost, FramePoseTerm, frame_id, pose_array
from nvc_pin.systems.arm import (
    CirclePath,
    Figure8Path,
    PoseTarget,
    WaypointPath,
    arm_task,
    parse_pose,
    random_poses,
    run_arm_task,
    solve_ik,
    tool_frame,
)
from nvc_pin.systems.arm.kinematics import manipulability, ready_posture

ROBOTS = ("panda", "ur5", "z1")
WEIGHTS = dict(frame_weight=[3.0, 2.0, 1.0, 0.5, 0.7, 0.2], frame_terminal_weight=[5.0, 5.0, 5.0, 1.0, 1.0, 1.0])


@pytest.fixture(scope="module", params=ROBOTS)
def arm(request):
    return Robot.from_example_robot_data(request.param)


def _trajectory(robot, rng, N):
    X = np.array([np.concatenate([pin.randomConfiguration(robot.model), rng.normal(size=robot.nv)])
                  for _ in range(N + 1)])
    return X, rng.normal(size=(N, robot.nu))


def _cost(robot, X, targets, backend):
    n = robot.ndx
    return FramePoseCost(robot, tool_frame(robot), targets, 0.2 * np.eye(n), x_goal=X[0], P=0.3 * np.eye(n),
                         R_u=0.1 * np.eye(robot.nu), u_ref=np.ones(robot.nu), backend=backend, **WEIGHTS)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frame_cost_gradient_matches_central_differences_on_the_manifold(arm, seed):
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    N, dt, h = 4, 0.01, 1e-6
    X, U = _trajectory(arm, rng, N)
    targets = [pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.5, 0.5, 3)) for _ in range(N + 1)]
    cost = _cost(arm, X, targets, "python")
    _, G, Gu = cost.total_and_gradients(X, U, dt)
    worst = 0.0
    for k in range(N + 1):
        for i in range(arm.nv):
            d = np.zeros(arm.nv)
            d[i] = h
            Xp, Xm = X.copy(), X.copy()
            Xp[k, : arm.nq] = pin.integrate(arm.model, X[k, : arm.nq], d)
            Xm[k, : arm.nq] = pin.integrate(arm.model, X[k, : arm.nq], -d)
            fd = (cost.total(Xp, U, dt) - cost.total(Xm, U, dt)) / (2 * h)
            worst = max(worst, abs(fd - G[k, i]) / max(1.0, abs(fd)))
    assert worst < 1e-5, f"{arm.name}: dJ/dq off central differences by {worst:.2e} (relative)"
    for k, i in [(0, 0), (N - 1, arm.nu - 1)]:  # the control term is quadratic: a long step is exact
        dU = np.zeros_like(U)
        dU[k, i] = 1e-3
        fd = (cost.total(X, U + dU, dt) - cost.total(X, U - dU, dt)) / 2e-3
        assert Gu[k, i] == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_compiled_frame_cost_equals_the_python_one(arm):
    if compiled_module("auto", "test") is None:
        pytest.skip("no compiled module")
    rng = np.random.default_rng(3)
    pin.seed(3)
    N, dt = 6, 0.005
    X, U = _trajectory(arm, rng, N)
    targets = [pin.SE3.Random() for _ in range(N + 1)]
    J_py, G_py, Gu_py = _cost(arm, X, targets, "python").total_and_gradients(X, U, dt)
    compiled = _cost(arm, X, targets, "compiled")
    J_c, G_c, Gu_c = compiled.total_and_gradients(X, U, dt)
    assert J_c == pytest.approx(J_py, rel=1e-12)
    np.testing.assert_allclose(G_c, G_py, rtol=1e-10, atol=1e-12 * np.abs(G_py).max())
    np.testing.assert_allclose(Gu_c, Gu_py, rtol=1e-12, atol=1e-14)
    assert compiled.total(X, U, dt) == pytest.approx(J_py, rel=1e-12)
    assert len(compiled.native_cost_args()) == 5
    bad = X.copy()
    bad[2, 0] = np.nan
    assert compiled.total(bad, U, dt) == float("inf")


def test_gauss_newton_model_is_the_hessian_at_the_target_and_positive_semidefinite():
    robot = Robot.from_example_robot_data("ur5")
    frame = tool_frame(robot)
    rng = np.random.default_rng(4)
    q = ready_posture(robot, frame)
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    term = FramePoseTerm(robot, frame, [40.0, 40.0, 40.0, 2.0, 2.0, 2.0], 0.0)
    H = term.running_hessian(q, d.oMf[frame_id(robot, frame)])
    # at zero error the Gauss-Newton model is the exact Hessian of 1/2 e^T W e
    term.set_targets(d.oMf[frame_id(robot, frame)], 2)
    h = 1e-5
    X = np.tile(np.concatenate([q, np.zeros(robot.nv)]), (2, 1))
    fd = np.empty((robot.nv, robot.nv))
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = h
        Gp, Gm = np.zeros((2, robot.ndx)), np.zeros((2, robot.ndx))
        for G, s in ((Gp, 1), (Gm, -1)):
            Xs = X.copy()
            Xs[0, : robot.nq] = pin.integrate(robot.model, q, s * e)
            term.add_to(Xs, 1.0, G)
        fd[:, i] = (Gp[0, : robot.nv] - Gm[0, : robot.nv]) / (2 * h)
    np.testing.assert_allclose(H, fd, atol=1e-6 * np.abs(H).max())
    assert np.linalg.eigvalsh(0.5 * (H + H.T)).min() > -1e-9
    # away from the target the model stays positive semi-definite
    X2 = np.array([np.concatenate([pin.randomConfiguration(robot.model), rng.normal(size=robot.nv)]) for _ in range(3)])
    term.set_targets(pin.SE3.Random(), 3)
    for block in term.gauss_newton(X2, 0.01):
        assert np.linalg.eigvalsh(0.5 * (block + block.T)).min() > -1e-9


def test_targets_and_their_typed_errors(tmp_path):
    p = parse_pose("0.1, 0.2, 0.3")
    np.testing.assert_allclose(p.translation, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(p.rotation, np.eye(3))
    q = parse_pose("0.1,0.2,0.3,0,0,1.5707963267948966")
    np.testing.assert_allclose(q.rotation @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    for bad in ("1,2", "1,2,3,4", "a,b,c", "1,2,nan"):
        with pytest.raises(InvalidParameter, match="target pose"):
            parse_pose(bad)
    c = CirclePath([0.5, 0.0, 0.4], 0.05, 2.0)
    H = c.poses(0.3, 0.01, 5)
    for k in range(5):
        np.testing.assert_allclose(H[k], c.pose_at(0.3 + 0.01 * k).homogeneous, atol=1e-15)
    np.testing.assert_allclose(c.pose_at(0.0).translation, [0.55, 0.0, 0.4])
    np.testing.assert_allclose(c.pose_at(0.5).translation, [0.5, 0.05, 0.4], atol=1e-15)
    assert np.linalg.norm(c.pose_at(0.77).translation - c.centre) == pytest.approx(0.05)
    f8 = Figure8Path([0.0, 0.0, 0.0], 0.1, 4.0)
    np.testing.assert_allclose(f8.pose_at(1.0).translation, [0.1, 0.0, 0.0], atol=1e-15)
    with pytest.raises(InvalidParameter, match="size"):
        CirclePath([0, 0, 0], -1.0, 2.0)
    with pytest.raises(InvalidParameter, match="centre"):
        CirclePath([0, 0], 0.1, 2.0)
    with pytest.raises(InvalidParameter, match="plane normal"):
        CirclePath([0, 0, 0], 0.1, 2.0, normal=[0, 0, 0])
    csv = tmp_path / "path.csv"
    csv.write_text("t,x,y,z\n0,0.4,0,0.3\n1,0.5,0,0.3\n2,0.5,0.1,0.3,0,0,0.5\n")
    w = WaypointPath.from_csv(csv)
    np.testing.assert_allclose(w.pose_at(0.5).translation, [0.45, 0.0, 0.3])
    np.testing.assert_allclose(w.pose_at(9.0).translation, [0.5, 0.1, 0.3])
    np.testing.assert_allclose(w.pose_at(-1.0).translation, [0.4, 0.0, 0.3])
    (tmp_path / "bad.csv").write_text("t,x,y,z\n0,1,2\n")
    with pytest.raises(InvalidParameter, match="bad.csv:2"):
        WaypointPath.from_csv(tmp_path / "bad.csv")
    (tmp_path / "back.csv").write_text("1,0,0,0\n0,0,0,1\n")
    with pytest.raises(InvalidParameter, match="increasing"):
        WaypointPath.from_csv(tmp_path / "back.csv")
    with pytest.raises(InvalidParameter, match="CSV"):
        WaypointPath.from_csv(tmp_path / "missing.csv")
    with pytest.raises(ShapeError):
        pose_array(np.zeros((3, 3)))
    with pytest.raises(NonFiniteError):
        pose_array(np.full((4, 4), np.nan))
    with pytest.raises(InvalidParameter):
        PoseTarget([0.1, 0.2, 0.3])


def test_tool_frames_ready_postures_and_inverse_kinematics():
    names = {"panda": "panda_hand_tcp", "ur5": "tool0", "xarm7": "link_eef"}
    for name, frame in names.items():
        robot = Robot.from_example_robot_data(name)
        assert tool_frame(robot) == frame
        q0 = ready_posture(robot, frame)
        assert manipulability(robot, frame, q0) > 0.05, f"{name}: the ready posture is near a singularity"
        poses, qs = random_poses(robot, frame, 3, seed=1, start_q=q0)
        for pose in poses:
            sol = solve_ik(robot, frame, pose, q0, position_tol=1e-8, angle_tol=1e-8)
            assert sol.converged and sol.position < 1e-8 and sol.angle < 1e-8
    z1 = Robot.from_example_robot_data("z1")
    assert tool_frame(z1) == "gripperStator"  # the gripper's jaw is not the tool
    robot = Robot.from_example_robot_data("ur5")
    with pytest.raises(InvalidParameter, match="reaches inside the joint limits"):
        arm_task(robot, pin.SE3(np.eye(3), np.array([3.0, 0.0, 0.0])), generated=False)
    with pytest.raises(FrameNotFound, match="nowhere"):
        arm_task(robot, pin.SE3.Identity(), "nowhere", generated=False)
    with pytest.raises(InvalidParameter, match="frame_weight"):
        arm_task(robot, pin.SE3.Identity(), frame_weight=-1.0, generated=False)
    with pytest.raises(InvalidParameter, match="frame weight"):
        FramePoseTerm(robot, "tool0", [1.0, 2.0], 0.0)


def _ready_tool(robot):
    """``(frame, q0, M0)``: the tool frame, the ready posture and the tool's pose there."""
    frame = tool_frame(robot)
    q0 = ready_posture(robot, frame)
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q0)
    return frame, q0, d.oMf[frame_id(robot, frame)].copy()


def test_the_frame_model_feeds_the_rollout_gains_and_ilqr():
    from nvc_pin.control.baselines.ilqr import ILQR

    robot = Robot.from_example_robot_data("ur5")
    frame, q0, start = _ready_tool(robot)
    task = arm_task(robot, pin.SE3(start.rotation, start.translation + [0.05, 0.0, 0.0]), frame, q0, generated=False)
    p = task.problem
    W = p.cost_model.gain_weights(np.tile(task.x_start, (p.N + 1, 1)), p.dt)
    assert W.shape == (p.N + 1, robot.ndx, robot.ndx)
    assert np.abs(W[0] - p.dt * p.cost_model.Q).max() > 1.0 * p.dt  # the frame's block is in
    ilqr = ILQR(p, u_min=-np.asarray(task.reach.settings.u_max), u_max=np.asarray(task.reach.settings.u_max),
                U_init=task.controller_kwargs["U_init"])
    J0 = p.cost(task.x_start, ilqr.plan)
    plan, info = ilqr.improve(task.x_start, ilqr.plan.copy())
    assert np.isfinite(info.J) and p.cost(task.x_start, plan) < 0.9 * J0


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco")


def test_ur5_reaches_a_pose_on_mujoco_with_torques_at_1khz(mujoco):
    robot = Robot.from_example_robot_data("ur5")
    frame = tool_frame(robot)
    q0 = ready_posture(robot, frame)
    poses, _ = random_poses(robot, frame, 1, seed=7, start_q=q0)
    task = arm_task(robot, poses[0], frame, q0, generated=False)
    run = run_arm_task(task, 4.0, "mujoco", torque_rate=1000.0)
    assert run.result.plant["torque_rate"] == 1000.0
    assert run.reached(), run.summary()
    assert run.final_position < 2e-3 and np.degrees(run.final_angle) < 2.0
    assert run.limit_violation() == 0.0 and run.torque_share() <= 1.0


def test_panda_follows_a_circle_on_mujoco(mujoco):
    robot = Robot.from_example_robot_data("panda")
    frame, q0, start = _ready_tool(robot)
    circle = CirclePath(start.translation - [0.05, 0.0, 0.0], 0.05, 2.0, start.rotation)
    task = arm_task(robot, circle, frame, q0, generated=False)
    run = run_arm_task(task, 3.0, "mujoco", torque_rate=1000.0)
    assert run.result.status.value == "completed"
    # the target went round; the tool stays on it after the first period (about 2 mm on 6 s runs)
    assert np.ptp(run.errors.target[:, 1]) > 0.09
    assert run.errors.rms_position(after=2.0) < 5e-3, run.summary(2.0)


def test_cli_target_pose_and_errors(tmp_path, capsys, mujoco):
    out = tmp_path / "run.json"
    rc = main(["urdf", "ur5", "--target-pose", "0.45,0.15,0.45", "--plant", "mujoco", "--duration", "3",
               "--no-generated", "--quiet", "--json", str(out)])
    s = json.loads(out.read_text())
    assert rc == 0, s
    assert s["final_position_m"] < 2e-3 and s["torque_rate"] == 1000.0
    capsys.readouterr()
    assert main(["urdf", "ur5", "--track", str(tmp_path / "none.csv"), "--quiet"]) == 2
    assert "circle, figure8 or a CSV file" in capsys.readouterr().err
    assert main(["urdf", "ur5", "--target-pose", "1,2", "--quiet"]) == 2
    assert "3 or 6 finite numbers" in capsys.readouterr().err


def test_cli_interactive_viewer_runs_and_leaves_no_server(capsys):
    from nvc_pin.viz import server as viz_server

    rc = main(["urdf", "ur5", "--target-frame", "tool0", "--meshcat", "--duration", "0.5", "--plant", "rk4",
               "--no-generated"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "Meshcat viewer: http://127.0.0.1:" in out and "final tool error" in out
    assert not viz_server._LIVE
