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
import meshcat.transformations as mtf
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import VisualizationError
from .markers import Markers, load_markers, marker_frames, marker_series
from .scene import LoadedRobot, frame_boxes, frame_camera, load_robot, scene_bounds, visual_model_of
from .server import MeshcatServer

#: ``to_display_q(t, q) -> q``: map a stored configuration to the one to draw, e.g. undo a
#: biped's stance/swing relabelling so each physical leg keeps its colour.
DisplayMap = Callable[[float, np.ndarray], np.ndarray]

#: ``follow="auto"`` follows the robot when the box it sweeps is this many times wider
#: (horizontally) than the robot's own box in any frame (a long walk, not a cart-pole)
FOLLOW_RATIO = 3.0
#: the followed point is the centre of the robot's box averaged over this window [s]
FOLLOW_WINDOW = 1.0
#: at most this many frames' boxes are computed for following (the rest interpolated)
FOLLOW_SAMPLES = 2000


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


@dataclass
class CameraPlan:
    """What the camera frames and, when following, how far the scene is shifted per frame.

    meshcat 0.3.2's orbit controls always aim at the world origin, so a moving camera rig would
    look back there: a followed robot is kept in view by shifting the scene instead. Every node
    under ``/meshcat`` (robot, ghost, markers) moves back by ``shifts[f]`` and the ground grid by
    the same amount modulo its cell (and the same height), so the ground scrolls under a robot
    that stays in view.

    Attributes:
        lower, upper: corners of the box framed by the (fixed) camera [m], ``(3,)``.
        shifts: ``(F, 3)`` position of the followed point [m], drawn at the world origin where
            meshcat's camera aims: the centre of the robot's box averaged over
            :data:`FOLLOW_WINDOW` horizontally, its mean height over all frames vertically (the
            grid moves down with the scene, so the ground stays under the robot); or ``None``
            for a fixed view of the whole swept scene.
    """

    lower: np.ndarray
    upper: np.ndarray
    shifts: np.ndarray | None = None


#: meshcat's root of everything nvc_pin draws, and its ground grid (a 20 m GridHelper, 40 cells)
SCENE_NODE, GRID_NODE, GRID_CELL = "/meshcat", "/Grid", 0.5


def plan_camera(robot: object, frames: Frames, follow: bool | str = "auto") -> CameraPlan:
    """A fixed view of the whole swept scene, or one that follows the robot.

    Args:
        follow: ``True`` (follow), ``False`` (fixed) or ``"auto"``: follow when the swept box
            is more than :data:`FOLLOW_RATIO` times wider than the robot in any one frame.
            A followed view frames the robot's largest single-frame box plus how far the
            robot strays from the averaged point, so the robot stays in view.
    """
    if follow not in (True, False, "auto"):
        raise VisualizationError(f"follow = {follow!r} is invalid; expected True, False or 'auto'")
    visual = visual_model_of(robot)
    if follow is False:
        return CameraPlan(*scene_bounds(robot.model, visual, frames.qs))
    n = len(frames.qs)
    idx = np.unique(np.linspace(0, n - 1, min(n, FOLLOW_SAMPLES)).round().astype(int))
    blo, bhi = frame_boxes(robot.model, visual, frames.qs[idx])
    lo, hi = blo.min(axis=0), bhi.max(axis=0)
    robot_width = float((bhi - blo)[:, :2].max())
    if follow == "auto" and not float((hi - lo)[:2].max()) > FOLLOW_RATIO * max(robot_width, 1e-6):
        return CameraPlan(lo, hi)
    fps = 1.0 / (frames.times[1] - frames.times[0]) if n > 1 else 1.0
    centres = 0.5 * (blo + bhi)
    allc = np.column_stack([np.interp(np.arange(n), idx, centres[:, i]) for i in range(3)])
    w = max(1, int(round(FOLLOW_WINDOW * fps)))
    padded = np.pad(allc, ((w // 2, w - 1 - w // 2), (0, 0)), mode="edge")
    kernel = np.ones(w) / w
    followed = np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(3)])
    shifts = followed.copy()  # the followed point is drawn at the world origin, where meshcat aims
    shifts[:, 2] = followed[:, 2].mean()  # one height for all frames: the robot's bounce stays visible
    # every sampled frame's box, shifted back, stays inside the framed box
    slo, shi = blo - shifts[idx], bhi - shifts[idx]
    return CameraPlan(slo.min(axis=0), shi.max(axis=0), shifts)


def _scene_shift(shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Transforms of the scene root and of the grid for a followed travel ``shift`` [m]."""
    grid = np.array([np.mod(shift[0], GRID_CELL), np.mod(shift[1], GRID_CELL), shift[2]])
    return mtf.translation_matrix(-shift), mtf.translation_matrix(-grid)


def build_scene(viewer: meshcat.Visualizer, robot: object, frames: Frames, markers: Markers | None,
                root: str = "robot", follow: bool | str = "auto") -> tuple[LoadedRobot, CameraPlan]:
    """Load robot, ghost and markers, place them at the first frame and aim the camera
    (:func:`plan_camera`)."""
    loaded = load_robot(viewer, robot, root)
    loaded.display(frames.qs[0])
    if markers is not None:
        if markers.goal_q is not None:
            goal = np.asarray(markers.goal_q, dtype=float)
            if goal.shape != (robot.model.nq,):
                raise VisualizationError(f"goal_q has shape {goal.shape}; expected ({robot.model.nq},)")
            load_robot(viewer, robot, f"{root}_goal", color=markers.goal_color, show_fixed=False).display(goal)
        load_markers(viewer, markers)
    plan = plan_camera(robot, frames, follow)
    frame_camera(viewer, plan.lower, plan.upper)
    return loaded, plan


def _marker_values(markers: Markers | None, frames: Frames, n_samples: int) -> dict[str, np.ndarray]:
    if markers is None:
        return {}
    return {k: frames.interpolate(v) for k, v in marker_series(markers, n_samples).items()}


def show_frame(viewer: meshcat.Visualizer, loaded: LoadedRobot, frames: Frames, f: int,
               markers: Markers | None, values: dict[str, np.ndarray], camera: CameraPlan | None = None) -> None:
    """Place robot and markers at frame ``f`` in a live viewer (the scene shifted when following)."""
    loaded.display(frames.qs[f])
    if camera is not None and camera.shifts is not None:
        scene, grid = _scene_shift(camera.shifts[f])
        viewer[SCENE_NODE].set_transform(scene)
        viewer[GRID_NODE].set_transform(grid)
    if markers is not None:
        for path, T, props in marker_frames(markers, values, f):
            if T is not None:
                viewer[path].set_transform(T)
            for key, value in props.items():
                viewer[path].set_property(key, value)


def build_animation(viewer: meshcat.Visualizer, loaded: LoadedRobot, frames: Frames, fps: float,
                    markers: Markers | None = None, values: dict[str, np.ndarray] | None = None,
                    camera: CameraPlan | None = None) -> manim.Animation:
    """A Meshcat animation with one key per frame (frame ``f`` at ``f / fps`` seconds); the
    scene's shift is keyed too when ``camera`` follows the robot (:class:`CameraPlan`)."""
    anim = manim.Animation(default_framerate=fps)
    shifts = None if camera is None else camera.shifts
    for f, q in enumerate(frames.qs):
        with anim.at_frame(viewer, f) as frame:
            for path, T in zip(loaded.paths, loaded.transforms(q)):
                frame[path].set_transform(T)
            if shifts is not None:
                scene, grid = _scene_shift(shifts[f])
                frame[SCENE_NODE].set_transform(scene)
                frame[GRID_NODE].set_transform(grid)
            if markers is not None:
                for path, T, props in marker_frames(markers, values or {}, f):
                    if T is not None:
                        frame[path].set_transform(T)
                    for key, value in props.items():
                        frame[path].set_property(key, "vector3", value)
    return anim


def record_html(robot: object, times: npt.ArrayLike, qs: npt.ArrayLike, path: str | os.PathLike,
                fps: float = 30.0, markers: Markers | None = None, to_display_q: DisplayMap | None = None,
                loop: bool = False, verbose: bool = False, follow: bool | str = "auto") -> str:
    """Write a self-contained HTML animation of a trajectory that plays offline at real speed.

    Args:
        robot: an :class:`nvc_pin.model.robot.Robot` (``.model`` and ``.visual_model``).
        times: sample times [s], shape ``(T,)``, non-decreasing.
        qs: configurations ``(T, nq)`` or states ``(T, nq + nv)`` at ``times``.
        path: output ``.html`` file (folders are created).
        fps: animation frames per second of trajectory time [1/s].
        markers: optional goal ghost, points and arrows (series aligned with ``times``).
        to_display_q: optional map ``(t, q) -> q`` applied to every sample before drawing.
        loop: repeat the animation instead of playing it once when the page opens.
        verbose: print the temporary server's URL and log.
        follow: the camera follows the robot (``True``), looks at the whole swept scene
            (``False``), or follows only when the robot travels far compared with its size
            (``"auto"``: a long walk; see :func:`plan_camera`).

    Returns:
        The path written, as a string.
    """
    t, q = check_trajectory(robot, times, qs)
    frames = sample_frames(robot.model, t, q, fps, to_display_q)
    values = _marker_values(markers, frames, len(t))
    with MeshcatServer(verbose=verbose) as (viewer, _url):
        loaded, camera = build_scene(viewer, robot, frames, markers, follow=follow)
        anim = build_animation(viewer, loaded, frames, fps, markers, values, camera)
        viewer.set_animation(anim, play=True, repetitions=1_000_000 if loop else 1)
        html = viewer.static_html()
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(html)
    return path
