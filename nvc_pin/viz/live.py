"""Live viewing of a trajectory in a private loopback Meshcat server, at real speed."""

from __future__ import annotations

import time

import meshcat
import numpy.typing as npt

from .markers import Markers
from .recording import DisplayMap, _marker_values, build_scene, check_trajectory, sample_frames, show_frame
from .server import MeshcatServer


def _play(viewer: meshcat.Visualizer, robot: object, times: npt.ArrayLike, qs: npt.ArrayLike, loop: bool,
          fps: float, speed: float, markers: Markers | None, to_display_q: DisplayMap | None,
          follow: bool | str = "auto") -> int:
    t, q = check_trajectory(robot, times, qs)
    frames = sample_frames(robot.model, t, q, fps, to_display_q)
    values = _marker_values(markers, frames, len(t))
    loaded, camera = build_scene(viewer, robot, frames, markers, follow=follow)
    shown = 0
    while True:
        start = time.perf_counter()
        for f, tf in enumerate(frames.times):
            delay = start + tf / speed - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            elif delay < -1.0 / fps and f + 1 < len(frames.times):
                continue  # behind real time: drop this frame
            show_frame(viewer, loaded, frames, f, markers, values, camera)
            shown += 1
        if not loop:
            return shown


def play_live(robot: object, times: npt.ArrayLike, qs: npt.ArrayLike, loop: bool = False, *, fps: float = 30.0,
              speed: float = 1.0, markers: Markers | None = None, to_display_q: DisplayMap | None = None,
              viewer: meshcat.Visualizer | None = None, wait_for_browser: bool = True,
              verbose: bool = True, follow: bool | str = "auto") -> int:
    """Play a trajectory in a live Meshcat viewer at real speed.

    Without ``viewer`` a private server bound to 127.0.0.1 is started (and killed when
    this returns or is interrupted, e.g. by Ctrl-C); its URL is printed when ``verbose``.
    A looping playback runs until KeyboardInterrupt, which ends it quietly.

    Args:
        robot: an :class:`nvc_pin.model.robot.Robot`.
        times: sample times [s], ``(T,)``.
        qs: configurations ``(T, nq)`` or states ``(T, nq + nv)``.
        loop: start over at the end, until interrupted.
        fps: frames sent per second of trajectory time [1/s].
        speed: playback rate (1 = real time; 0.5 = slow motion).
        markers: optional goal ghost, points and arrows (see :mod:`nvc_pin.viz.markers`).
        to_display_q: optional map ``(t, q) -> q`` applied before drawing.
        viewer: draw into this visualizer instead of starting a server.
        wait_for_browser: block until a browser tab is connected before playing.
        verbose: print the viewer URL.
        follow: the camera follows the robot (``True``), stays on the whole swept scene
            (``False``) or follows a robot that travels far (``"auto"``; see
            :func:`nvc_pin.viz.recording.plan_camera`).

    Returns:
        The number of frames sent.
    """
    speed = float(speed)
    if speed <= 0:
        from ..exceptions import VisualizationError

        raise VisualizationError(f"speed = {speed} is invalid; expected a positive playback rate")
    if viewer is not None:
        if wait_for_browser:
            viewer.wait()
        return _play(viewer, robot, times, qs, loop, fps, speed, markers, to_display_q, follow)
    with MeshcatServer() as (live, url):
        if verbose:
            print(f"Meshcat viewer: {url}" + (" (waiting for a browser to connect)" if wait_for_browser else ""))
        if wait_for_browser:
            live.wait()
        try:
            return _play(live, robot, times, qs, loop, fps, speed, markers, to_display_q, follow)
        except KeyboardInterrupt:
            return 0
