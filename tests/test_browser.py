"""The HTML recording renders in headless Chromium and animates links where Pinocchio puts them.

Needs the Playwright Python package and Debian's ``/usr/bin/chromium`` (apt ``chromium``);
skipped when either is missing.
"""

from __future__ import annotations

import io
import os
import shutil

import numpy as np
import pytest

from nvc_pin.robot import Robot
from nvc_pin.robots import project_urdf
from nvc_pin.viz import geometry_transforms, record_html

CHROMIUM = os.environ.get("NVC_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]

sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright Python package is not installed")
if not (os.path.isfile(CHROMIUM) or shutil.which(CHROMIUM)):
    pytest.skip(f"no Chromium at {CHROMIUM} (apt install chromium, or set NVC_CHROMIUM)", allow_module_level=True)

Image = pytest.importorskip("PIL.Image")

MATRIX_OF = """(path) => {
    const o = viewer.scene_tree.find(path).object;
    viewer.scene.updateMatrixWorld(true);
    return {object: Array.from(o.matrixWorld.elements), scene: Array.from(viewer.scene.matrixWorld.elements)};
}"""


def _seek(page, t: float) -> None:
    page.evaluate(f"viewer.animator.pause(); viewer.animator.seek({t}); viewer.set_dirty();")
    page.wait_for_timeout(400)


def _png(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), dtype=float)


@pytest.fixture(scope="module")
def page_and_truth(tmp_path_factory):
    robot = Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])
    t = np.arange(31) / 30.0
    th = np.pi * (1.0 - t)
    qs = np.c_[0.4 * np.sin(2 * t), np.cos(th), np.sin(th)]
    path = record_html(robot, t, qs, tmp_path_factory.mktemp("html") / "cartpole.html", fps=30)
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 800, "height": 600})
            page.goto("file://" + os.path.abspath(path))
            page.wait_for_function("window.viewer && viewer.animator && viewer.animator.actions.length > 0",
                                   timeout=30_000)
            yield page, robot, t, qs
        finally:
            browser.close()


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
