"""A person in headless Chromium moves the target's sliders and presses the buttons; Python sees it.

Same skip rules as ``tests/test_browser.py``: needs the Playwright Python package and a Chromium
(``nvc_pin.viz.browser``); skipped with the reason when either is missing. The helpers
(:mod:`browser_helpers`) act on the page as a user does, so a later test can drive a running
controller the same way.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import psutil
import pytest
from browser_helpers import click_button, launched_browser, move_slider, open_live_viewer, slider_value, wait_until

from nvc_pin.viz import MeshcatServer, TargetControls
from nvc_pin.viz import server as viz_server
from nvc_pin.viz.controls import PAUSE, POSITION_NAMES, PUSH


@pytest.fixture(scope="module")
def browser():
    with launched_browser() as b:
        yield b


@pytest.fixture
def live_controls(browser):
    """A live server, target controls on it, and a page showing them; the server's pid is checked gone after."""
    start = pin.SE3(np.eye(3), np.array([0.3, -0.1, 0.5]))
    with MeshcatServer() as (viewer, url):
        pid = next(iter(viz_server._LIVE))
        controls = TargetControls(viewer, start, span=0.2)
        page = open_live_viewer(browser, url, (*POSITION_NAMES, PAUSE, PUSH))
        try:
            yield controls, page
        finally:
            page.close()
            controls.close()
    assert not viz_server._LIVE
    assert wait_until(lambda: not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE,
                      timeout=5), f"the Meshcat bridge {pid} outlived its server"


def test_slider_moves_the_target_in_python(live_controls):
    controls, page = live_controls
    before = controls.pose()
    move_slider(page, "x [m]", 0.35)
    moved = wait_until(lambda: abs(controls.pose().translation[0] - 0.35) < 1e-9, timeout=10)
    assert moved, f"x is {controls.pose().translation[0]} in Python after the page set 0.35"
    after = controls.pose()
    np.testing.assert_allclose(after.translation - before.translation, [0.05, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(after.rotation, before.rotation, atol=1e-12)
    move_slider(page, "yaw [deg]", 30.0)
    assert wait_until(lambda: abs(controls.values[5] - 30.0) < 1e-9, timeout=10)
    np.testing.assert_allclose(controls.pose().rotation, pin.rpy.rpyToMatrix(0.0, 0.0, np.radians(30.0)), atol=1e-12)


def test_python_sets_a_slider_in_the_page(live_controls):
    controls, page = live_controls
    controls.set_value("z [m]", 0.6)
    assert wait_until(lambda: abs(slider_value(page, "z [m]") - 0.6) < 1e-9, timeout=10)
    assert controls.values[2] == pytest.approx(0.6)


def test_pause_and_push_buttons_reach_python(live_controls):
    controls, page = live_controls
    assert not controls.paused
    click_button(page, PAUSE)
    assert wait_until(lambda: controls.paused, timeout=10)
    click_button(page, PAUSE)
    assert wait_until(lambda: not controls.paused, timeout=10)
    assert controls.pop_pushes() == 0
    click_button(page, PUSH)
    assert wait_until(lambda: controls.pop_pushes() == 1, timeout=10)
    assert controls.pop_pushes() == 0


def test_moving_the_x_slider_moves_the_running_arms_tool(browser):
    """The tool follows the page: NVC runs the Panda on MuJoCo in a thread, the page moves the x slider
    by 10 cm, and the tool gets there within 2 mm while the run goes on."""
    import threading

    from nvc_pin.model.robot import Robot
    from nvc_pin.ocp.frame_cost import frame_id
    from nvc_pin.systems.arm import tool_frame
    from nvc_pin.systems.arm.interactive import run_interactive
    from nvc_pin.systems.arm.kinematics import ready_posture

    pytest.importorskip("mujoco")
    robot = Robot.from_example_robot_data("panda")
    frame = tool_frame(robot)
    fid, data = frame_id(robot, frame), robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, ready_posture(robot, frame))
    x0 = float(data.oMf[fid].translation[0])
    seen: dict = {}

    def on_step(t, x):
        pin.framesForwardKinematics(robot.model, data, x[: robot.nq])
        seen["t"], seen["tool"] = t, data.oMf[fid].translation.copy()

    done = threading.Event()
    with MeshcatServer() as server:
        out: dict = {}
        worker = threading.Thread(target=lambda: out.setdefault("run", run_interactive(
            robot, server, 300.0, frame=frame, plant="mujoco", on_step=on_step, stop_event=done)), daemon=True)
        worker.start()
        # the page opens once the run goes (its controls all made), as a user's does
        assert wait_until(lambda: seen.get("t", 0.0) > 0.5, timeout=60), "the run did not start"
        page = open_live_viewer(browser, server.url, POSITION_NAMES, timeout_ms=120_000)  # the meshes load slowly
        try:
            move_slider(page, "x [m]", round(x0 + 0.1, 3))
            target_x = round(x0 + 0.1, 3)
            reached = wait_until(lambda: abs(seen["tool"][0] - target_x) < 2e-3, timeout=120)
            tool = seen["tool"].copy()
            if reached:  # and it stays there a while
                t_reached = seen["t"]
                wait_until(lambda: seen["t"] > t_reached + 1.0, timeout=60)
        finally:
            done.set()
            page.close()
            worker.join(timeout=120)
    assert reached, f"the tool is at x = {tool[0]:.4f} m, the slider at {target_x:.4f} m"
    run = out["run"]
    assert run.result.status.value == "stopped", run.result.reason
    # at the end, still there: within 2 mm of the moved target, which moved by the slider's 10 cm
    assert run.errors.position[-1] < 2e-3
    np.testing.assert_allclose(run.errors.target[-1, 0] - x0, 0.1, atol=1e-3)
