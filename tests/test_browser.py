"""The HTML recording renders in headless Chromium and animates links where Pinocchio puts them.

Needs the Playwright Python package, Pillow and a Chromium (``nvc_pin.viz.browser``: Debian's
apt ``chromium`` on the PATH, or ``NVC_CHROMIUM``); skipped with the reason when one is missing.
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
from browser_helpers import launched_browser

from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.viz import geometry_transforms, record_html

MATRIX_OF = """(path) => {
    const o = viewer.scene_tree.find(path).object;
    viewer.scene.updateMatrixWorld(true);
    return {object: Array.from(o.matrixWorld.elements), scene: Array.from(viewer.scene.matrixWorld.elements)};
}"""


def _seek(page, t: float) -> None:
    page.evaluate(f"viewer.animator.pause(); viewer.animator.seek({t}); viewer.set_dirty();")
    page.wait_for_timeout(400)


def _png(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), dtype=float)


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium through Playwright (``browser_helpers``)."""
    pytest.importorskip("PIL.Image", reason="Pillow is not installed (screenshots)")
    with launched_browser() as b:
        yield b


def _open(browser, path):
    """A page showing the recording at ``path``, its animation loaded."""
    page = browser.new_page(viewport={"width": 800, "height": 600})
    page.goto("file://" + os.path.abspath(path))
    page.wait_for_function("window.viewer && viewer.animator && viewer.animator.actions.length > 0", timeout=30_000)
    return page


@pytest.fixture(scope="module")
def page_and_truth(browser, tmp_path_factory):
    robot = Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])
    t = np.arange(31) / 30.0
    th = np.pi * (1.0 - t)
    qs = np.c_[0.4 * np.sin(2 * t), np.cos(th), np.sin(th)]
    path = record_html(robot, t, qs, tmp_path_factory.mktemp("html") / "cartpole.html", fps=30)
    page = _open(browser, path)
    yield page, robot, t, qs
    page.close()


def test_scene_renders_the_robot(page_and_truth):
    page, *_ = page_and_truth
    _seek(page, 0.5)
    shown = _png(page)
    assert shown.std() > 5.0, "blank screenshot"
    page.evaluate("viewer.scene_tree.find(['meshcat', 'robot']).object.visible = false; viewer.set_dirty();")
    page.wait_for_timeout(400)
    hidden = _png(page)
    page.evaluate("viewer.scene_tree.find(['meshcat', 'robot']).object.visible = true; viewer.set_dirty();")
    changed = np.mean(np.abs(shown - hidden).sum(axis=2) > 30)
    assert changed > 0.002, f"the robot covers only {changed:.4%} of the image"


@pytest.mark.parametrize("frame", [0, 12, 30])
def test_animated_link_matches_forward_kinematics(page_and_truth, frame):
    page, robot, t, qs = page_and_truth
    _seek(page, t[frame])
    m = page.evaluate(MATRIX_OF, ["meshcat", "robot", "visuals", "pole_1"])
    scene = np.array(m["scene"]).reshape(4, 4).T  # three.js stores column-major
    world = np.linalg.solve(scene, np.array(m["object"]).reshape(4, 4).T)  # meshcat world (z up)
    expected = geometry_transforms(robot.model, robot.visual_model, qs[frame])[3]
    np.testing.assert_allclose(world[:3, 3], expected[:3, 3], atol=1e-5)
    np.testing.assert_allclose(world[:3, :3], expected[:3, :3], atol=1e-5)


def test_followed_robot_stays_in_view(browser, tmp_path):
    """A long drive with ``follow="auto"``: in the page the scene is shifted back by the planned
    travel, and the robot still covers the image at the end (a view of the whole 20 m would
    leave it a few pixels, and meshcat's camera always aims at the world origin)."""
    from nvc_pin.viz.recording import plan_camera, sample_frames

    robot = Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])
    t = np.arange(61) / 30.0
    qs = np.c_[10.0 * t, np.full(t.size, -1.0), np.zeros(t.size)]
    shifts = plan_camera(robot, sample_frames(robot.model, t, qs, 30.0)).shifts
    page = _open(browser, record_html(robot, t, qs, tmp_path / "drive.html", fps=30))
    try:
        _seek(page, t[-1])
        m = page.evaluate(MATRIX_OF, ["meshcat"])
        scene = np.array(m["scene"]).reshape(4, 4).T
        root = np.linalg.solve(scene, np.array(m["object"]).reshape(4, 4).T)
        np.testing.assert_allclose(root[:3, 3], -shifts[-1], atol=1e-4)
        shown = _png(page)
        page.evaluate("viewer.scene_tree.find(['meshcat', 'robot']).object.visible = false; viewer.set_dirty();")
        page.wait_for_timeout(400)
        changed = np.mean(np.abs(shown - _png(page)).sum(axis=2) > 30)
    finally:
        page.close()
    assert changed > 0.002, f"the robot covers only {changed:.4%} of the image at the end of the drive"
