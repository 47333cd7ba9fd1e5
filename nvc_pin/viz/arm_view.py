"""An arm reaching for a target, drawn live while the controller runs, and the same in a recording.

:class:`ArmTaskView` draws, in a live viewer, the robot at its configuration, the target's
frame as a triad (x red, y green, z blue) and two paths: where the tool went (orange) and
where the target went (cyan). Each :meth:`ArmTaskView.update` stores the positions; the
robot and the triad are redrawn at most ``draw_rate`` times a second, the paths (whole
polylines, resent) at most ``path_rate`` times, so a fast control loop does not flood the
server. :func:`arm_task_markers` gives the same drawing for
:func:`~nvc_pin.viz.recording.record_html`: the triad animated, both paths whole.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import meshcat
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import FrameNotFound, InvalidParameter, ShapeError
from .markers import Color, Markers, PathMarker, TriadMarker, polyline_object, triad_object
from .scene import LoadedRobot, load_robot

TOOL_COLOR: Color = (1.0, 0.55, 0.0)
TARGET_COLOR: Color = (0.0, 0.8, 0.9)


def _pose_matrix(pose: pin.SE3 | npt.ArrayLike, what: str) -> np.ndarray:
    M = pose.homogeneous if isinstance(pose, pin.SE3) else np.asarray(pose, dtype=float)
    if M.shape != (4, 4):
        raise ShapeError(what, M.shape, "(4, 4) or a pinocchio.SE3")
    return M


class ArmTaskView:
    """The robot, its target's frame and the tool's and target's paths in a live Meshcat viewer.

    Args:
        viewer: a connected visualizer (e.g. from :class:`~nvc_pin.viz.MeshcatServer`).
        robot: an :class:`nvc_pin.model.robot.Robot` with visual geometry; loaded under
            ``"robot"`` unless ``loaded`` is given.
        tool_frame: the frame whose origin is the tool point (when ``update`` gets no ``tool_pose``).
        root: node under which the triad and paths are drawn (``root/target``,
            ``root/tool_path``, ``root/target_path``).
        triad_scale: length of the target triad's axes [m].
        draw_rate, path_rate: most redraws per second of the robot and triad, and of the
            paths [1/s] (``inf``: every update).
        max_points: each path keeps its last ``max_points`` positions.
        loaded: the robot already loaded in ``viewer`` (then it is not loaded again).
        clock: the time source [s] that the rates are measured with.

    Raises:
        FrameNotFound: ``tool_frame`` is not a frame of the model.
        InvalidParameter: a rate or ``triad_scale`` that is not positive, ``max_points < 2``.
    """

    def __init__(self, viewer: meshcat.Visualizer, robot: object, tool_frame: str, root: str = "task",
                 triad_scale: float = 0.1, draw_rate: float = 30.0, path_rate: float = 10.0,
                 max_points: int = 5000, loaded: LoadedRobot | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        model = robot.model
        if not model.existFrame(tool_frame):
            raise FrameNotFound(tool_frame, [f.name for f in model.frames])
        for name, rate in (("draw_rate", draw_rate), ("path_rate", path_rate)):
            if not rate > 0:
                raise InvalidParameter(name, rate, "a positive rate [1/s] (inf: every update)")
        if int(max_points) < 2:
            raise InvalidParameter("max_points", max_points, "an integer >= 2")
        self.viewer, self.root, self.clock = viewer, root, clock
        self.model, self.data = model, model.createData()
        self.tool_id = model.getFrameId(tool_frame)
        self._draw_period, self._path_period = 1.0 / draw_rate, 1.0 / path_rate
        self._last_draw = self._last_path = -np.inf
        self._tool: deque[np.ndarray] = deque(maxlen=int(max_points))
        self._target: deque[np.ndarray] = deque(maxlen=int(max_points))
        self._q: np.ndarray | None = None
        self._target_pose: np.ndarray | None = None
        self.loaded = loaded if loaded is not None else load_robot(viewer, robot, "robot")
        viewer[f"{root}/target"].set_object(triad_object(triad_scale))

    @property
    def tool_path(self) -> np.ndarray:
        """The tool positions stored so far, ``(N, 3)`` [m]."""
        return np.array(self._tool).reshape(-1, 3)

    @property
    def target_path(self) -> np.ndarray:
        """The target positions stored so far, ``(N, 3)`` [m]."""
        return np.array(self._target).reshape(-1, 3)

    def tool_pose(self, q: npt.ArrayLike) -> pin.SE3:
        """The tool frame's world pose at configuration ``q`` ``(nq,)``."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.tool_id].copy()

    def update(self, q: npt.ArrayLike, target_pose: pin.SE3 | npt.ArrayLike,
               tool_pose: pin.SE3 | npt.ArrayLike | None = None) -> bool:
        """Store one step and redraw what is due.

        Args:
            q: the robot's configuration ``(nq,)``.
            target_pose: the target, a ``pin.SE3`` or (4, 4) [m].
            tool_pose: the tool's pose; default the forward kinematics of ``tool_frame`` at ``q``.

        Returns:
            Whether the robot and triad were redrawn.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise ShapeError("q", q.shape, f"({self.model.nq},)")
        target = _pose_matrix(target_pose, "target_pose")
        tool = self.tool_pose(q).homogeneous if tool_pose is None else _pose_matrix(tool_pose, "tool_pose")
        self._tool.append(tool[:3, 3].copy())
        self._target.append(target[:3, 3].copy())
        self._q, self._target_pose = q.copy(), target.copy()
        now = self.clock()
        if now - self._last_path >= self._path_period and self._draw_paths():
            self._last_path = now
        if now - self._last_draw >= self._draw_period:
            self._draw_robot()
            self._last_draw = now
            return True
        return False

    def flush(self) -> None:
        """Draw the latest state now (e.g. at the end of a run)."""
        if self._q is not None:
            self._draw_robot()
            self._draw_paths()

    def clear_paths(self) -> None:
        """Forget both paths (the drawn lines stay until the next redraw)."""
        self._tool.clear()
        self._target.clear()

    def _draw_robot(self) -> None:
        self.loaded.display(self._q)
        self.viewer[f"{self.root}/target"].set_transform(self._target_pose)

    def _draw_paths(self) -> bool:
        """Resend both polylines; ``False`` (nothing drawn) while a path has fewer than two points."""
        if len(self._tool) < 2:
            return False
        self.viewer[f"{self.root}/tool_path"].set_object(polyline_object(self.tool_path, TOOL_COLOR))
        self.viewer[f"{self.root}/target_path"].set_object(polyline_object(self.target_path, TARGET_COLOR))
        return True


def arm_task_markers(tool_positions: npt.ArrayLike, target_positions: npt.ArrayLike,
                     target_poses: npt.ArrayLike, triad_scale: float = 0.1,
                     goal_q: npt.ArrayLike | None = None) -> Markers:
    """What :func:`~nvc_pin.viz.recording.record_html` needs to draw an arm's task.

    Args:
        tool_positions: ``(T, 3)`` tool positions at the recording's times [m] (its path).
        target_positions: ``(T, 3)`` target positions [m] (the target's path).
        target_poses: ``(T, 4, 4)`` target transforms [m] (the animated triad), or one (4, 4).
        triad_scale: length of the triad's axes [m].
        goal_q: optional configuration drawn as a ghost.

    Returns:
        :class:`~nvc_pin.viz.markers.Markers` with the triad ``target`` and the paths
        ``tool_path`` (orange) and ``target_path`` (cyan); ``T`` must equal the recording's
        number of samples.
    """
    tool = np.asarray(tool_positions, dtype=float)
    goal = np.asarray(target_positions, dtype=float)
    for what, arr in (("tool_positions", tool), ("target_positions", goal)):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ShapeError(what, arr.shape, "(T, 3)")
    if len(tool) != len(goal):
        raise ShapeError("target_positions", goal.shape, f"({len(tool)}, 3), as many rows as tool_positions")
    return Markers(goal_q=goal_q, triads=[TriadMarker("target", target_poses, triad_scale)],
                   paths=[PathMarker("tool_path", tool, TOOL_COLOR), PathMarker("target_path", goal, TARGET_COLOR)])
