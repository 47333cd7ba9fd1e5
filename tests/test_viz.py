"""Meshcat viewing: HTML recordings, the loopback server and its clean-up."""

from __future__ import annotations

import base64
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pinocchio as pin
import psutil
import pytest
import umsgpack

from nvc_pin.exceptions import VisualizationError
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.viz import ArrowMarker, Markers, MeshcatServer, PointMarker, geometry_transforms, play_live, record_html
from nvc_pin.viz.recording import sample_frames

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def cartpole() -> Robot:
    return Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])


def swing(n: int = 31, dt: float = 1 / 30) -> tuple[np.ndarray, np.ndarray]:
    """A short cart-pole trajectory: the cart slides, the pole turns from down to up."""
    t = np.arange(n) * dt
    th = np.pi * (1.0 - t / t[-1])
    return t, np.c_[0.4 * np.sin(2 * t), np.cos(th), np.sin(th)]


def html_commands(html: str) -> list[dict]:
    """The Meshcat commands inlined in a static page (undecodable geometry payloads skipped)."""
    out = []
    for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html):
        try:
            out.append(umsgpack.unpackb(base64.b64decode(b)))
        except umsgpack.UnpackException:
            continue
    return out


def test_recording_is_self_contained_and_animated(cartpole, tmp_path):
    t, qs = swing()
    markers = Markers(goal_q=np.array([0.0, 1.0, 0.0]), points=[PointMarker("contact", [0.0, 0.0, 0.0])],
                      arrows=[ArrowMarker("force", np.zeros((len(t), 3)), np.c_[np.sin(t), 0 * t, 0 * t], 0.1)])
    path = record_html(cartpole, t, qs, tmp_path / "sub" / "cartpole.html", fps=30, markers=markers)
    assert os.path.isfile(path)
    with open(path, encoding="utf-8") as fh:
        html = fh.read()
    assert re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html) is None
    assert "<script src" not in html and "MeshCat.Viewer" in html
    anims = [c for c in html_commands(html) if isinstance(c, dict) and c.get("type") == "set_animation"]
    assert len(anims) == 1
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    pole = clips["/meshcat/robot/visuals/pole_1"]
    assert pole["fps"] == 30
    position = next(tr for tr in pole["tracks"] if tr["name"] == ".position")
    assert len(position["keys"]) == len(t)  # one frame per 1/30 s: real speed
    model = cartpole.model
    expected = geometry_transforms(model, cartpole.visual_model, qs[10])[3][:3, 3]
    np.testing.assert_allclose(position["keys"][10]["value"], expected, atol=1e-9)
    assert "/meshcat/markers/force/shaft" in clips and "/meshcat/markers/contact" in clips


def test_geometry_transforms_follow_forward_kinematics(cartpole):
    q = np.array([0.3, np.cos(0.7), np.sin(0.7)])
    T = geometry_transforms(cartpole.model, cartpole.visual_model, q)
    # the pole's tip sphere sits 0.5 m from the hinge along the pole
    np.testing.assert_allclose(T[3][:3, 3], [0.3 + 0.5 * np.sin(0.7), 0.0, 0.5 * np.cos(0.7)], atol=1e-12)


def test_sample_frames_interpolate_and_map(cartpole):
    t = np.array([0.0, 0.1, 0.1, 0.2])  # an event stored twice at t = 0.1
    qs = np.array([[0.0, 1, 0], [0.1, 1, 0], [0.5, 1, 0], [0.6, 1, 0]])
    flips = []
    frames = sample_frames(cartpole.model, t, qs, fps=20,
                           to_display_q=lambda tt, q: (flips.append(tt), q * [2, 1, 1])[1])
    np.testing.assert_allclose(frames.times, [0.0, 0.05, 0.1, 0.15, 0.2])
    np.testing.assert_allclose(frames.qs[:, 0], [0.0, 0.1, 1.0, 1.1, 1.2], atol=1e-12)
    assert len(flips) == 4
    assert all(pin.isNormalized(cartpole.model, q) for q in frames.qs)


def test_bad_inputs_raise_visualization_error(cartpole, tmp_path):
    t, qs = swing()
    with pytest.raises(VisualizationError, match="expected"):
        record_html(cartpole, t, qs[:, :2], tmp_path / "x.html")
    bare = Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"], load_visuals=False)
    with pytest.raises(VisualizationError, match="no visual geometry"):
        record_html(bare, t, qs, tmp_path / "x.html")
    with pytest.raises(VisualizationError, match="shape"):
        record_html(cartpole, t, qs, tmp_path / "x.html", markers=Markers(points=[PointMarker("p", np.zeros((2, 3)))]))


def _listening(pid: int) -> list:
    return [c.laddr for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]


def test_server_binds_loopback_only_and_is_gone_after_exit():
    with MeshcatServer() as (_viewer, url):
        pid = _server_pid()
        addrs = _listening(pid)
        assert len(addrs) >= 2, addrs  # ZMQ and HTTP
        assert all(a.ip == "127.0.0.1" for a in addrs), addrs
        assert url.startswith("http://127.0.0.1:")
        assert os.getpgid(pid) == pid  # its own process group
    assert not _alive(pid)


def _server_pid() -> int:
    from nvc_pin.viz import server

    (pid,) = server._LIVE
    return pid


def _alive(pid: int, wait: float = 5.0) -> bool:
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return False
        except psutil.NoSuchProcess:
            return False
        time.sleep(0.05)
    return True


CHILD = textwrap.dedent("""
    import signal, sys, time
    # a background job inherits SIGINT ignored (then Python installs no KeyboardInterrupt):
    # act like an interactive program, whatever started the test
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from nvc_pin.viz import MeshcatServer
    with MeshcatServer() as (viewer, url):
        from nvc_pin.viz import server
        print(list(server._LIVE)[0], flush=True)
        time.sleep(60)
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_no_server_survives_a_signalled_parent(sig):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        pid = int(child.stdout.readline().strip() or 0)
        assert pid > 0, child.stderr.read().decode()
        assert psutil.pid_exists(pid)
        child.send_signal(sig)
        child.wait(timeout=10)
        assert not _alive(pid), f"meshcat server {pid} outlived its parent after {sig.name}"
    finally:
        if child.poll() is None:
            child.kill()


def test_play_live_runs_and_cleans_up(cartpole):
    from nvc_pin.viz import server

    t, qs = swing(n=7, dt=0.05)
    start = time.perf_counter()
    shown = play_live(cartpole, t, qs, wait_for_browser=False, verbose=False, fps=20)
    assert time.perf_counter() - start >= 0.25  # real speed: 0.3 s of trajectory
    assert shown >= 2
    assert not server._LIVE


def drive(n: int = 61, dt: float = 1 / 30, speed: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """The cart drives far (``speed`` [m/s] for 2 s), the pole hanging: a long journey."""
    t = np.arange(n) * dt
    return t, np.c_[speed * t, np.full(n, -1.0), np.zeros(n)]


def test_camera_follows_a_robot_that_travels_far(cartpole):
    from nvc_pin.viz.recording import plan_camera
    from nvc_pin.viz.scene import frame_boxes

    t, q = drive()
    frames = sample_frames(cartpole.model, t, q, 30.0)
    plan = plan_camera(cartpole, frames, "auto")
    assert plan.shifts is not None and plan.shifts.shape == (len(frames.qs), 3)
    assert np.all(plan.shifts[:, 2] == plan.shifts[0, 2])  # one height for the whole recording
    # the shift follows the cart (averaged over FOLLOW_WINDOW: it lags at most half a window of travel)
    assert np.abs(plan.shifts[:, 0] - frames.qs[:, 0]).max() <= 0.5 * 10.0 * 1.0 + 1e-9
    assert plan.shifts[-1, 0] > 15.0
    # the framed box is the robot's size, not the 20 m journey, and holds every shifted frame
    assert (plan.upper - plan.lower)[0] < 12.0
    lo, hi = frame_boxes(cartpole.model, cartpole.visual_model, frames.qs)
    assert np.all(lo - plan.shifts >= plan.lower - 1e-9) and np.all(hi - plan.shifts <= plan.upper + 1e-9)
    fixed = plan_camera(cartpole, frames, False)
    assert fixed.shifts is None and fixed.upper[0] - fixed.lower[0] > 19.0
    assert plan_camera(cartpole, frames, True).shifts is not None


def test_camera_stays_fixed_for_a_swing_and_rejects_bad_follow(cartpole):
    from nvc_pin.viz.recording import plan_camera

    t, q = swing()
    frames = sample_frames(cartpole.model, t, q, 30.0)
    assert plan_camera(cartpole, frames, "auto").shifts is None
    with pytest.raises(VisualizationError, match="follow"):
        plan_camera(cartpole, frames, "yes")


def test_following_recording_shifts_the_scene(cartpole, tmp_path):
    from nvc_pin.viz.recording import GRID_CELL, plan_camera

    t, q = drive()
    html = open(record_html(cartpole, t, q, tmp_path / "drive.html", fps=30), encoding="utf-8").read()
    anims = [c for c in html_commands(html) if isinstance(c, dict) and c.get("type") == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    shifts = plan_camera(cartpole, sample_frames(cartpole.model, t, q, 30.0), "auto").shifts
    scene = next(tr for tr in clips["/meshcat"]["tracks"] if tr["name"] == ".position")
    grid = next(tr for tr in clips["/Grid"]["tracks"] if tr["name"] == ".position")
    assert len(scene["keys"]) == len(t)
    np.testing.assert_allclose([k["value"] for k in scene["keys"]], -shifts, atol=1e-9)
    g = np.array([k["value"] for k in grid["keys"]])
    assert np.all(g[:, :2] <= 1e-12) and np.all(g[:, :2] > -GRID_CELL)  # the grid scrolls within one cell
    np.testing.assert_allclose(g[:, 2], -shifts[:, 2], atol=1e-12)  # and stays under the robot
    # a swing keeps the fixed view: no scene track
    t, q = swing()
    html = open(record_html(cartpole, t, q, tmp_path / "swing.html", fps=30), encoding="utf-8").read()
    anims = [c for c in html_commands(html) if isinstance(c, dict) and c.get("type") == "set_animation"]
    assert "/meshcat" not in {a["path"] for a in anims[0]["animations"]}


# ------------------------------------------------------------------ the Chromium lookup (nvc_pin.viz.browser)
def _fake_executable(folder, name: str) -> str:
    path = folder / name
    path.write_text("#!/bin/sh\n")
    path.chmod(0o755)
    return str(path)


def test_chromium_lookup_takes_the_path_then_the_environment(tmp_path, monkeypatch):
    from nvc_pin.viz.browser import ChromiumNotFound, find_chromium

    monkeypatch.delenv("NVC_CHROMIUM", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ChromiumNotFound, match="chromium on the PATH, chromium-browser on the PATH"):
        find_chromium()
    second = _fake_executable(tmp_path, "chromium-browser")
    assert find_chromium() == second
    first = _fake_executable(tmp_path, "chromium")
    assert find_chromium() == first  # Debian's name first
    other = _fake_executable(tmp_path, "my-chromium")
    monkeypatch.setenv("NVC_CHROMIUM", "my-chromium")  # a name on the PATH
    assert find_chromium() == other
    monkeypatch.setenv("NVC_CHROMIUM", str(tmp_path / "missing"))  # set, but wrong: no fallback to the PATH
    with pytest.raises(ChromiumNotFound, match="NVC_CHROMIUM=") as err:
        find_chromium()
    assert err.value.tried == [f"NVC_CHROMIUM={tmp_path / 'missing'}"]


def test_chromium_lookup_from_the_shell(tmp_path):
    """``python -m nvc_pin.viz.browser`` (what ``.ci/run`` calls): the path and 0, or the reason and 1."""
    env = dict(os.environ, PATH=f"{tmp_path}{os.pathsep}{os.path.dirname(sys.executable)}")
    env.pop("NVC_CHROMIUM", None)
    found = _fake_executable(tmp_path, "chromium")
    cmd = [sys.executable, "-m", "nvc_pin.viz.browser"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=60, check=False)
    assert out.returncode == 0 and out.stdout.strip() == found
    env["NVC_CHROMIUM"] = str(tmp_path / "missing")
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=60, check=False)
    assert out.returncode == 1 and "no Chromium found" in out.stderr and out.stdout == ""
