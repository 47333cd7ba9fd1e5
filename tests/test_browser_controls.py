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
