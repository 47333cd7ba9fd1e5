"""An arm's target pose moved by hand from the Meshcat page while the controller runs.

:class:`TargetControls` adds six sliders and two buttons to the page (see :mod:`nvc_pin.viz.gui`):

- ``x [m]``, ``y [m]``, ``z [m]``: the target's world position, each over the initial value
  plus or minus ``span``, in steps of 1 mm;
- ``roll [deg]``, ``pitch [deg]``, ``yaw [deg]``: its orientation as roll-pitch-yaw angles in
  **degrees** (``R = Rz(yaw) Ry(pitch) Rx(roll)``, Pinocchio's ``pin.rpy.rpyToMatrix``), each
  over the initial angle plus or minus ``angle_span``, in steps of 1 degree;
- ``pause / resume``: each press flips :attr:`TargetControls.paused`;
- ``push the tool``: each press adds one to the pending pushes that :meth:`TargetControls.pop_pushes`
  hands over.

The controller loop reads :meth:`~TargetControls.pose`, :attr:`~TargetControls.paused` and
:meth:`~TargetControls.pop_pushes` at each step; none of them blocks (the inputs that arrived
are taken from a socket without waiting), and all may be called from any thread.
"""

from __future__ import annotations

import threading

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import InvalidParameter, NonFiniteError, ShapeError
from .gui import Button, ControlEvent, ControlPanel, Slider

#: slider names, in the order of :attr:`TargetControls.values`
POSITION_NAMES = ("x [m]", "y [m]", "z [m]")
ANGLE_NAMES = ("roll [deg]", "pitch [deg]", "yaw [deg]")
PAUSE, PUSH = "pause / resume", "push the tool"
#: slider steps: 1 mm and 1 degree
POSITION_STEP, ANGLE_STEP = 0.001, 1.0


def as_se3(pose: pin.SE3 | npt.ArrayLike, what: str = "pose") -> pin.SE3:
    """A ``pin.SE3`` from itself or a (4, 4) homogeneous transform [m]."""
    if isinstance(pose, pin.SE3):
        M = pose.homogeneous
    else:
        M = np.asarray(pose, dtype=float)
        if M.shape != (4, 4):
            raise ShapeError(what, M.shape, "(4, 4) or a pinocchio.SE3")
    if not np.all(np.isfinite(M)):
        raise NonFiniteError(what)
    R = M[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
        raise InvalidParameter(f"{what} rotation", R.round(6).tolist(), "a rotation matrix (orthonormal, det +1)")
    return pin.SE3(R.copy(), M[:3, 3].copy())


def pose_from_sliders(xyz: npt.ArrayLike, rpy_deg: npt.ArrayLike) -> pin.SE3:
    """The pose of position ``xyz`` [m] and roll-pitch-yaw ``rpy_deg`` [deg]:
    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (``pin.rpy.rpyToMatrix``)."""
    rpy = np.radians(np.asarray(rpy_deg, dtype=float))
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), np.asarray(xyz, dtype=float).copy())


def sliders_from_pose(pose: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz [m], rpy [deg])`` of a pose (``pin.rpy.matrixToRpy``, the inverse of :func:`pose_from_sliders`)."""
    return pose.translation.copy(), np.degrees(pin.rpy.matrixToRpy(pose.rotation))


class TargetControls:
    """Sliders for a target pose, a pause/resume button and a push button in a live Meshcat page.

    Args:
        server: a running :class:`~nvc_pin.viz.MeshcatServer`, its ``(viewer, url)`` handle, or
            its visualizer.
        initial_pose: the target at the start, a ``pin.SE3`` or a (4, 4) transform [m]; the
            sliders' ranges are centred on it.
        span: each position slider covers the initial value +- ``span`` [m].
        angle_span: each angle slider covers the initial angle +- ``angle_span`` [deg], in (0, 180].
        timeout: how long to wait for the server to answer [s].

    Raises:
        InvalidParameter: ``span <= 0``, ``angle_span`` outside (0, 180], or a rotation that is not one.
        NonFiniteError: an initial pose with NaN or infinite entries.
        ShapeError: an initial pose that is neither a ``pin.SE3`` nor (4, 4).
        VisualizationError: the server is not nvc_pin's, or does not answer.

    Attributes:
        initial_pose: the pose given; ``lower``, ``upper``: the sliders' bounds, in the order
            x, y, z [m], roll, pitch, yaw [deg].
    """

    def __init__(self, server: object, initial_pose: pin.SE3 | npt.ArrayLike, span: float = 0.3,
                 angle_span: float = 180.0, timeout: float = 5.0) -> None:
        span, angle_span = float(span), float(angle_span)
        if not (np.isfinite(span) and span > 0):
            raise InvalidParameter("span", span, "a positive distance [m]")
        if not (np.isfinite(angle_span) and 0 < angle_span <= 180):
            raise InvalidParameter("angle_span", angle_span, "an angle in (0, 180] [deg]")
        self.initial_pose = as_se3(initial_pose, "initial_pose")
        xyz, rpy = sliders_from_pose(self.initial_pose)
        start = np.concatenate([xyz, rpy])
        half = np.array([span] * 3 + [angle_span] * 3)
        self.lower, self.upper = start - half, start + half
        self._lock = threading.Lock()
        self._values = start.copy()
        self._paused = False
        self._pushes = 0
        self.panel = ControlPanel(server, timeout)
        for i, name in enumerate(POSITION_NAMES + ANGLE_NAMES):
            step = POSITION_STEP if i < 3 else ANGLE_STEP
            self.panel.add(Slider(name, start[i], self.lower[i], self.upper[i], step))
        self.panel.add(Button(PAUSE))
        self.panel.add(Button(PUSH))

    # ------------------------------------------------------------------ reads (any thread, never block)
    def _take_input(self) -> None:
        """Apply the browser's inputs that arrived (call with the lock held)."""
        for event in self.panel.poll():
            self._apply(event)

    def _apply(self, event: ControlEvent) -> None:
        names = POSITION_NAMES + ANGLE_NAMES
        if event.name in names and event.value is not None:
            i = names.index(event.name)
            self._values[i] = float(np.clip(event.value, self.lower[i], self.upper[i]))
        elif event.name == PAUSE:
            self._paused = not self._paused
        elif event.name == PUSH:
            self._pushes += 1

    @property
    def values(self) -> np.ndarray:
        """The sliders now: ``(6,)`` x, y, z [m], roll, pitch, yaw [deg]."""
        with self._lock:
            self._take_input()
            return self._values.copy()

    def pose(self) -> pin.SE3:
        """The target pose the sliders give now (see :func:`pose_from_sliders`)."""
        v = self.values
        return pose_from_sliders(v[:3], v[3:])

    @property
    def paused(self) -> bool:
        """Whether the run is paused (``pause / resume`` pressed an odd number of times)."""
        with self._lock:
            self._take_input()
            return self._paused

    def pop_pushes(self) -> int:
        """How many times ``push the tool`` was pressed since the last call (then 0)."""
        with self._lock:
            self._take_input()
            n, self._pushes = self._pushes, 0
            return n

    # ------------------------------------------------------------------ writes (the drawing thread)
    def set_value(self, name: str, value: float) -> None:
        """Set slider ``name`` (one of :data:`POSITION_NAMES` [m] or :data:`ANGLE_NAMES` [deg]) here
        and in the page, clipped to its range."""
        names = POSITION_NAMES + ANGLE_NAMES
        if name not in names:
            raise InvalidParameter("slider name", name, f"one of {list(names)}")
        if not np.isfinite(value):
            raise InvalidParameter(f"slider {name!r} value", value, "a finite number")
        i = names.index(name)
        with self._lock:
            self._take_input()  # older browser input must not overwrite this value later
            self._values[i] = float(np.clip(value, self.lower[i], self.upper[i]))
            shown = self._values[i]
        self.panel.set_value(name, shown)

    def set_pose(self, pose: pin.SE3 | npt.ArrayLike) -> None:
        """Set all six sliders to ``pose`` (each clipped to its range)."""
        xyz, rpy = sliders_from_pose(as_se3(pose))
        for name, value in zip(POSITION_NAMES + ANGLE_NAMES, np.concatenate([xyz, rpy])):
            self.set_value(name, value)

    def set_paused(self, paused: bool) -> None:
        """Pause or resume from Python."""
        with self._lock:
            self._take_input()
            self._paused = bool(paused)

    def close(self) -> None:
        """Remove the controls from the page and stop listening."""
        self.panel.close()

    def __enter__(self) -> TargetControls:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
