"""Self-contained HTML recordings of a trajectory (Meshcat animation, plays offline).

:func:`record_html` starts a private loopback Meshcat server (no browser needed), loads
the robot, keys one animation frame every ``1 / fps`` seconds of trajectory time (so it
plays at real speed), and writes ``viewer.static_html()``: one HTML file with the
three.js viewer inlined and Meshcat's play/pause/scrub controls under "Animations".
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import meshcat
import meshcat.animation as manim
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import VisualizationError
from .markers import Markers, load_markers, marker_frames, marker_series
from .scene import LoadedRobot, frame_camera, load_robot, scene_bounds, visual_model_of
from .server import MeshcatServer

#: ``to_display_q(t, q) -> q``: map a stored configuration to the one to draw, e.g. undo a
#: biped's stance/swing relabelling so each physical leg keeps its colour.
DisplayMap = Callable[[float, np.ndarray], np.ndarray]


@dataclass
class Frames:
    """A trajectory resampled at a constant frame rate.

    Attributes:
        times: frame times [s] from the trajectory start, shape ``(F,)``, step ``1 / fps``.
        qs: configurations to draw, ``(F, nq)``.
        index, alpha: frame ``f`` lies between samples ``index[f]`` and ``index[f] + 1`` at
            fraction ``alpha[f]`` (for interpolating marker series).
    """

    times: np.ndarray
    qs: np.ndarray
    index: np.ndarray
    alpha: np.ndarray

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Linear interpolation of a per-sample series ``(T, d)`` at the frames: ``(F, d)``."""
        nxt = np.minimum(self.index + 1, len(values) - 1)
        a = self.alpha[:, None]
        return (1.0 - a) * values[self.index] + a * values[nxt]


def check_trajectory(robot: object, times: npt.ArrayLike, qs: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``times (T,)`` [s] and configurations ``(T, nq)``.

    ``qs`` may also be states ``(T, nq + nv)`` (``x = (q, v)``): the velocities are dropped.
    """
    nq, nv = robot.model.nq, robot.model.nv
    t = np.asarray(times, dtype=float).ravel()
    q = np.asarray(qs, dtype=float)
    if q.ndim != 2 or q.shape[1] not in (nq, nq + nv) or q.shape[0] != t.size:
        raise VisualizationError(
            f"qs has shape {q.shape}; expected ({t.size}, {nq}) configurations or ({t.size}, {nq + nv}) states "
            f"for times of length {t.size}"
        )
    if t.size == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise VisualizationError("times and qs must be non-empty and finite")
    if np.any(np.diff(t) < 0):
        raise VisualizationError("times must be non-decreasing")
    return t, q[:, :nq].copy()


def sample_frames(model: pin.Model, times: np.ndarray, qs: np.ndarray, fps: float,
                  to_display_q: DisplayMap | None = None) -> Frames:
    """Resample ``qs`` at ``fps`` frames per second of trajectory time.

    Each sample is mapped by ``to_display_q`` first, then consecutive samples are
    interpolated on the configuration manifold (``pin.interpolate``), so a relabelling at
    an impact never blends swapped coordinates. At repeated times (an event stored as a
    pre- and a post-impact sample) the later sample wins.
    """
    if fps <= 0:
        raise VisualizationError(f"fps = {fps} is invalid; expected a positive frame rate [1/s]")
    shown = np.array([to_display_q(float(t), q.copy()) for t, q in zip(times, qs)]) if to_display_q else qs
    if shown.shape != qs.shape:
        raise VisualizationError(f"to_display_q returned shape {shown.shape[1:]}; expected ({model.nq},)")
    duration = times[-1] - times[0]
    n = int(np.floor(duration * fps + 1e-9)) + 1
    tf = np.arange(n) / fps
    k = np.clip(np.searchsorted(times - times[0], tf, side="right") - 1, 0, len(times) - 1)
    nxt = np.minimum(k + 1, len(times) - 1)
    span = times[nxt] - times[k]
    alpha = np.where(span > 0, (tf - (times[k] - times[0])) / np.where(span > 0, span, 1.0), 0.0).clip(0.0, 1.0)
    q_f = np.array([pin.interpolate(model, shown[i], shown[j], a) for i, j, a in zip(k, nxt, alpha)])
    return Frames(tf, q_f, k, alpha)


def build_scene(viewer: meshcat.Visualizer, robot: object, frames: Frames, markers: Markers | None,
                root: str = "robot") -> LoadedRobot:
    """Load robot, ghost and markers, place them at the first frame and frame the camera."""
    visual = visual_model_of(robot)
    loaded = load_robot(viewer, robot, root)
    loaded.display(frames.qs[0])
    if markers is not None:
        if markers.goal_q is not None:
            goal = np.asarray(markers.goal_q, dtype=float)
            if goal.shape != (robot.model.nq,):
                raise VisualizationError(f"goal_q has shape {goal.shape}; expected ({robot.model.nq},)")
            load_robot(viewer, robot, f"{root}_goal", color=markers.goal_color, show_fixed=False).display(goal)
        load_markers(viewer, markers)
    lo, hi = scene_bounds(robot.model, visual, frames.qs)
    frame_camera(viewer, lo, hi)
    return loaded


def _marker_values(markers: Markers | None, frames: Frames, n_samples: int) -> dict[str, np.ndarray]:
    if markers is None:
        return {}
    return {k: frames.interpolate(v) for k, v in marker_series(markers, n_samples).items()}


def show_frame(viewer: meshcat.Visualizer, loaded: LoadedRobot, frames: Frames, f: int,
               markers: Markers | None, values: dict[str, np.ndarray]) -> None:
    """Place robot and markers at frame ``f`` in a live viewer."""
    loaded.display(frames.qs[f])
    if markers is not None:
        for path, T, props in marker_frames(markers, values, f):
            if T is not None:
                viewer[path].set_transform(T)
            for key, value in props.items():
                viewer[path].set_property(key, value)


def build_animation(viewer: meshcat.Visualizer, loaded: LoadedRobot, frames: Frames, fps: float,
                    markers: Markers | None = None, values: dict[str, np.ndarray] | None = None) -> manim.Animation:
    """A Meshcat animation with one key per frame (frame ``f`` at ``f / fps`` seconds)."""
    anim = manim.Animation(default_framerate=fps)
    for f, q in enumerate(frames.qs):
        with anim.at_frame(viewer, f) as frame:
            for path, T in zip(loaded.paths, loaded.transforms(q)):
                frame[path].set_transform(T)
            if markers is not None:
                for path, T, props in marker_frames(markers, values or {}, f):
                    if T is not None:
                        frame[path].set_transform(T)
                    for key, value in props.items():
                        frame[path].set_property(key, "vector3", value)
    return anim


def record_html(robot: object, times: npt.ArrayLike, qs: npt.ArrayLike, path: str | os.PathLike,
                fps: float = 30.0, markers: Markers | None = None, to_display_q: DisplayMap | None = None,
                loop: bool = False, verbose: bool = False) -> str:
    """Write a self-contained HTML animation of a trajectory that plays offline at real speed.

    Args:
        robot: an :class:`nvc_pin.robot.Robot` (``.model`` and ``.visual_model``).
        times: sample times [s], shape ``(T,)``, non-decreasing.
        qs: configurations ``(T, nq)`` or states ``(T, nq + nv)`` at ``times``.
        path: output ``.html`` file (folders are created).
        fps: animation frames per second of trajectory time [1/s].
        markers: optional goal ghost, points and arrows (series aligned with ``times``).
        to_display_q: optional map ``(t, q) -> q`` applied to every sample before drawing.
        loop: repeat the animation instead of playing it once when the page opens.
        verbose: print the temporary server's URL and log.

    Returns:
        The path written, as a string.
    """
    t, q = check_trajectory(robot, times, qs)
    frames = sample_frames(robot.model, t, q, fps, to_display_q)
    values = _marker_values(markers, frames, len(t))
    with MeshcatServer(verbose=verbose) as (viewer, _url):
        loaded = build_scene(viewer, robot, frames, markers)
        anim = build_animation(viewer, loaded, frames, fps, markers, values)
        viewer.set_animation(anim, play=True, repetitions=1_000_000 if loop else 1)
        html = viewer.static_html()
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(html)
    return path
