"""Live controls (sliders, buttons) and the arm-task drawing, without a browser.

The bridge is exercised end to end with a websocket client standing in for the page (tornado's,
which meshcat already needs): it gets the controls a tab would draw and sends what their
callbacks send. ``tests/test_browser_controls.py`` does the same through real Chromium.
"""

from __future__ import annotations

import asyncio
import base64
import json
import re
import threading

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import tornado.websocket
import umsgpack
import zmq
from browser_helpers import wait_until

from nvc_pin.exceptions import InvalidParameter, NonFiniteError, ShapeError, VisualizationError
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.viz import ArmTaskView, MeshcatServer, arm_task_markers, record_html
from nvc_pin.viz.controls import (
    ANGLE_NAMES,
    PAUSE,
    POSITION_NAMES,
    PUSH,
    TargetControls,
    pose_from_sliders,
    sliders_from_pose,
)
from nvc_pin.viz.gui import Button, ControlEvent, ControlPanel, DeleteControl, SetControlValue, Slider


@pytest.fixture(scope="module")
def cartpole() -> Robot:
    return Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])


class RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps every command's dict instead of sending it."""

    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, command) -> None:
        self.sent.append(command.lower())

    def objects(self, path: str) -> list[dict]:
        return [c for c in self.sent if c["type"] == "set_object" and c["path"] == path]


def line_points(command: dict) -> np.ndarray:
    """The vertices ``(N, 3)`` of a ``set_object`` command of a line."""
    ext = command["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(ext.data, dtype=np.float32).reshape(-1, 3)


# ------------------------------------------------------------------ commands the page's JS reads
def test_slider_and_button_commands_have_the_fields_the_viewer_reads():
    s = Slider('x "tip" [m]', 0.3, 0.1, 0.5, 0.001).lower()
    assert s["type"] == "set_control" and s["path"] == ""
    assert (s["name"], s["value"], s["min"], s["max"], s["step"]) == ('x "tip" [m]', 0.3, 0.1, 0.5, 0.001)
    # an arrow function (``this`` is the viewer inside Viewer.set_control's eval) with the name as a JS literal
    assert re.match(r"^\(value\) => \{", s["callback"])
    assert "this.connection" in s["callback"] and json.dumps(s["name"]) in s["callback"]
    assert "type: 'control'" in s["callback"] and "value: value" in s["callback"]
    b = Button("push").lower()
    assert b["type"] == "set_control" and b["name"] == "push" and b["callback"].startswith("() => {")
    assert not {"value", "min", "max", "step"} & set(b)  # no value: the viewer draws a button
    assert "value" not in b["callback"].split("JSON.stringify")[1]
    assert SetControlValue("x", 0.2).lower() == {"type": "set_control_value", "path": "", "name": "x",
                                                 "value": 0.2, "invoke_callback": False}
    assert DeleteControl("x").lower() == {"type": "delete_control", "path": "", "name": "x"}
    umsgpack.packb(s), umsgpack.packb(b)  # what window.send does with them


@pytest.mark.parametrize("kwargs, what", [
    (dict(value=0.0, min=1.0, max=0.0, step=0.1), "range"),
    (dict(value=0.0, min=-1.0, max=1.0, step=0.0), "step"),
    (dict(value=float("nan"), min=-1.0, max=1.0, step=0.1), "value"),
    (dict(value=2.0, min=-1.0, max=1.0, step=0.1), "value"),
])
def test_bad_slider_raises_invalid_parameter(kwargs, what):
    with pytest.raises(InvalidParameter, match=what):
        Slider("s", **kwargs)
    with pytest.raises(InvalidParameter, match="non-empty"):
        Button("")


# ------------------------------------------------------------------ pose from the sliders
def test_rpy_sliders_give_pinocchio_rotation_in_degrees():
    xyz, rpy = np.array([0.1, -0.2, 0.3]), np.array([10.0, -20.0, 30.0])
    M = pose_from_sliders(xyz, rpy)
    np.testing.assert_allclose(M.rotation, pin.rpy.rpyToMatrix(np.radians(rpy)), atol=1e-15)
    np.testing.assert_array_equal(M.translation, xyz)
    # yaw 90 deg alone turns x into y
    np.testing.assert_allclose(pose_from_sliders(xyz, [0, 0, 90]).rotation @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    back_xyz, back_rpy = sliders_from_pose(M)
    np.testing.assert_allclose(back_rpy, rpy, atol=1e-12)
    np.testing.assert_allclose(back_xyz, xyz, atol=1e-15)


@pytest.mark.parametrize("kwargs, error", [
    (dict(span=0.0), InvalidParameter),
    (dict(span=-0.1), InvalidParameter),
    (dict(span=float("nan")), InvalidParameter),
    (dict(angle_span=0.0), InvalidParameter),
    (dict(angle_span=200.0), InvalidParameter),
    (dict(initial_pose=np.full((4, 4), np.nan)), NonFiniteError),
    (dict(initial_pose=np.eye(3)), ShapeError),
    (dict(initial_pose=np.diag([1.0, 1.0, -1.0, 1.0])), InvalidParameter),
])
def test_bad_target_controls_raise_typed_errors_before_touching_a_server(kwargs, error):
    args = {"initial_pose": np.eye(4), **kwargs}
    with pytest.raises(error) as info:
        TargetControls(object(), **args)  # not a server: validation comes first
    name = next(iter(kwargs))
    assert name in str(info.value) or "rotation" in str(info.value)


def test_panel_refuses_what_is_not_a_meshcat_viewer():
    with pytest.raises(VisualizationError, match="MeshcatServer"):
        ControlPanel(object())


def test_panel_refuses_a_server_that_does_not_relay_input():
    """meshcat's own bridge answers an unknown command with an error: say which server is needed."""
    ctx = zmq.Context.instance()
    rep = ctx.socket(zmq.REP)
    port = rep.bind_to_random_port("tcp://127.0.0.1")

    def answer():
        rep.recv()
        rep.send(b"error: unrecognized comand")

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()

    class Window:
        zmq_socket = ctx.socket(zmq.REQ)

    Window.zmq_socket.setsockopt(zmq.LINGER, 0)
    Window.zmq_socket.connect(f"tcp://127.0.0.1:{port}")
    try:
        with pytest.raises(VisualizationError, match="does not relay browser input"):
            ControlPanel(meshcat.Visualizer(window=Window()))
    finally:
        thread.join(5)
        Window.zmq_socket.close(0)
        rep.close(0)


# ------------------------------------------------------------------ the bridge, a websocket client as the page
def _as_page(url: str, messages: list[dict | str], wanted: int) -> list[dict]:
    """Connect to the bridge as a tab does, collect the first ``wanted`` control commands it
    replays, then send ``messages`` (dicts as JSON, strings as they are)."""

    async def run() -> list[dict]:
        ws = await tornado.websocket.websocket_connect(url.replace("http://", "ws://").replace("/static/", "/"))
        got = []
        while len(got) < wanted:
            raw = await asyncio.wait_for(ws.read_message(), 10)
            cmd = umsgpack.unpackb(raw)
            if str(cmd.get("type", "")).endswith("control"):
                got.append(cmd)
        for m in messages:
            await ws.write_message(m if isinstance(m, str) else json.dumps(m))
        await asyncio.sleep(0.2)
        ws.close()
        return got

    return asyncio.run(run())


def test_bridge_replays_controls_and_relays_input():
    with MeshcatServer() as (viewer, url):
        start = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2), np.array([0.4, 0.0, 0.5]))
        controls = TargetControls(viewer, start, span=0.2)
        np.testing.assert_allclose(controls.values, [0.4, 0.0, 0.5, 0.0, 0.0, 90.0], atol=1e-12)
        assert controls.pose().isApprox(start, 1e-12)
        assert not controls.paused and controls.pop_pushes() == 0
        controls.set_value("z [m]", 0.55)
        controls.set_value("y [m]", 5.0)  # clipped to the slider's range
        np.testing.assert_allclose(controls.values[1:3], [0.2, 0.55])
        shown = _as_page(url, [
            {"type": "control", "name": "x [m]", "value": 0.45},
            {"type": "control", "name": PUSH}, {"type": "control", "name": PUSH},
            {"type": "control", "name": PAUSE},
            {"type": "control", "name": "not a control", "value": 1.0},
            {"type": "control", "name": "yaw [deg]", "value": "NaN"},
            "not json",
            {"type": "control", "name": "roll [deg]", "value": 5.0},  # sent last
        ], wanted=8)
        # a tab opened now gets every control, with the values set from Python
        by_name = {c["name"]: c for c in shown}
        assert list(by_name) == [*POSITION_NAMES, *ANGLE_NAMES, PAUSE, PUSH]
        assert by_name["z [m]"]["value"] == pytest.approx(0.55) and by_name["y [m]"]["value"] == pytest.approx(0.2)
        assert by_name["x [m]"]["min"] == pytest.approx(0.2) and by_name["x [m]"]["step"] == 0.001
        assert "value" not in by_name[PAUSE]
        assert wait_until(lambda: abs(controls.values[0] - 0.45) < 1e-12, timeout=10), controls.values
        np.testing.assert_allclose(controls.pose().translation, [0.45, 0.2, 0.55], atol=1e-12)
        assert wait_until(lambda: controls.values[3] == 5.0, timeout=10)
        assert controls.values[5] == pytest.approx(90.0, abs=1e-12)  # the malformed yaw was dropped
        assert controls.paused
        assert controls.pop_pushes() == 2 and controls.pop_pushes() == 0
        controls.set_paused(False)
        assert not controls.paused
        controls.close()
        assert not _as_page(url, [], wanted=0)  # deleted from the page: nothing replayed
    from nvc_pin.viz import server

    assert not server._LIVE


# ------------------------------------------------------------------ drawing
def test_arm_task_view_draws_triad_and_paths_at_most_at_its_rates(cartpole):
    window = RecordingWindow()
    now = [0.0]
    view = ArmTaskView(meshcat.Visualizer(window=window), cartpole, "pole", draw_rate=16.0, path_rate=8.0,
                       clock=lambda: now[0])
    assert window.objects("/meshcat/task/target")  # the triad
    triad = window.objects("/meshcat/task/target")[0]["object"]
    assert triad["object"]["type"] == "LineSegments"
    targets = [pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.1 * k), np.array([0.1 * k, 0.0, 0.5])) for k in range(8)]
    drawn, path_counts = [], []
    for k, target in enumerate(targets):
        now[0] = k / 32  # 32 Hz updates (binary fractions: no rounding at the period boundaries)
        drawn.append(view.update(np.array([0.05 * k, 1.0, 0.0]), target))
        path_counts.append(len(window.objects("/meshcat/task/tool_path")))
    assert drawn == [True, False] * 4  # robot and triad at 16 Hz
    # paths at 8 Hz: first at the first update with two points (k = 1), next 4 updates later
    assert path_counts == [0, 1, 1, 1, 1, 2, 2, 2]
    assert len(line_points(window.objects("/meshcat/task/tool_path")[-1])) == 6
    view.flush()
    tool = line_points(window.objects("/meshcat/task/tool_path")[-1])
    target = line_points(window.objects("/meshcat/task/target_path")[-1])
    # the pole frame sits at the hinge, on the cart: x = cart position, z = 0
    np.testing.assert_allclose(tool, [[0.05 * k, 0.0, 0.0] for k in range(8)], atol=1e-6)
    np.testing.assert_allclose(target, [t.translation for t in targets], atol=1e-6)
    np.testing.assert_allclose(view.tool_path, tool, atol=1e-6)
    last = [c for c in window.sent if c["type"] == "set_transform" and c["path"] == "/meshcat/task/target"][-1]
    np.testing.assert_allclose(np.array(last["matrix"]).reshape(4, 4).T, targets[-1].homogeneous, atol=1e-12)


def test_arm_task_view_rejects_unknown_frame_and_bad_rates(cartpole):
    from nvc_pin.exceptions import FrameNotFound

    viewer = meshcat.Visualizer(window=RecordingWindow())
    with pytest.raises(FrameNotFound, match="pole"):
        ArmTaskView(viewer, cartpole, "tool0")
    with pytest.raises(InvalidParameter, match="path_rate"):
        ArmTaskView(viewer, cartpole, "pole", path_rate=0.0)


def html_commands(html: str) -> list[dict]:
    """The Meshcat commands inlined in a static page (undecodable mesh payloads skipped)."""
    out = []
    for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html):
        try:
            cmd = umsgpack.unpackb(base64.b64decode(b))
        except umsgpack.UnpackException:
            continue
        if isinstance(cmd, dict):
            out.append(cmd)
    return out


def test_recording_holds_the_paths_and_animates_the_target_triad(cartpole, tmp_path):
    t = np.arange(16) / 30.0
    qs = np.c_[0.3 * t, np.ones_like(t), np.zeros_like(t)]
    tool = np.c_[0.3 * t, 0 * t, 0 * t]
    poses = np.array([pin.SE3(pin.rpy.rpyToMatrix(0, 0, 2.0 * s), np.array([0.5, s, 0.4])).homogeneous for s in t])
    markers = arm_task_markers(tool, poses[:, :3, 3], poses, triad_scale=0.05)
    with open(record_html(cartpole, t, qs, tmp_path / "arm.html", fps=30, markers=markers), encoding="utf-8") as fh:
        commands = html_commands(fh.read())
    objects = {c["path"]: c for c in commands if c.get("type") == "set_object"}
    np.testing.assert_allclose(line_points(objects["/meshcat/markers/tool_path"]), tool, atol=1e-6)
    np.testing.assert_allclose(line_points(objects["/meshcat/markers/target_path"]), poses[:, :3, 3], atol=1e-6)
    assert objects["/meshcat/markers/target"]["object"]["object"]["type"] == "LineSegments"
    (anim,) = [c for c in commands if c.get("type") == "set_animation"]
    clip = {a["path"]: a["clip"] for a in anim["animations"]}["/meshcat/markers/target"]
    tracks = {tr["name"]: tr["keys"] for tr in clip["tracks"]}
    np.testing.assert_allclose(tracks[".position"][7]["value"], poses[7, :3, 3], atol=1e-9)
    quat = pin.Quaternion(poses[7, :3, :3]).coeffs()  # three.js keys (x, y, z, w), as pinocchio
    got = np.array(tracks[".quaternion"][7]["value"])
    np.testing.assert_allclose(got * np.sign(got @ quat), quat, atol=1e-9)
    with pytest.raises(ShapeError, match="target_positions"):
        arm_task_markers(tool, poses[:-1, :3, 3], poses)


def test_a_slider_moved_in_one_tab_moves_in_the_others():
    with MeshcatServer() as (viewer, url):
        panel = ControlPanel(viewer)
        panel.add(Slider("gain", 1.0, 0.0, 2.0, 0.01))
        ws_url = url.replace("http://", "ws://").replace("/static/", "/")

        async def run() -> dict:
            a = await tornado.websocket.websocket_connect(ws_url)
            b = await tornado.websocket.websocket_connect(ws_url)
            for ws in (a, b):  # each gets the slider first
                assert umsgpack.unpackb(await asyncio.wait_for(ws.read_message(), 10))["name"] == "gain"
            await a.write_message(json.dumps({"type": "control", "name": "gain", "value": 1.5}))
            echo = umsgpack.unpackb(await asyncio.wait_for(b.read_message(), 10))
            a.close()
            b.close()
            return echo

        assert asyncio.run(run()) == {"type": "set_control_value", "name": "gain", "value": 1.5,
                                      "invoke_callback": False}
        events = wait_until(panel.poll, timeout=10)
        assert events == [ControlEvent("gain", 1.5)]
        panel.close()
