"""Where an arm's tool should be, as a function of time: a fixed pose or a path.

Every target gives :meth:`~Target.pose_at` (a ``pin.SE3`` at time ``t`` [s]) and
:meth:`~Target.poses` (homogeneous matrices (K, 4, 4) at ``t0 + k dt``), what the controller
samples over its horizon before each update.

* :class:`PoseTarget`: one pose (``--target-pose x,y,z[,roll,pitch,yaw]``; :func:`parse_pose`).
* :class:`CirclePath`, :class:`Figure8Path`: the tool's position on a circle of radius ``size``
  [m], or a figure eight (a lemniscate of Gerono, ``size`` its half width) of period ``period`` [s]
  about ``centre``, in a plane through the centre (default: the horizontal one); the orientation held.
  Both start at ``centre + (size, 0, 0)`` (circle) or at ``centre`` (figure eight).
* :class:`WaypointPath`: waypoints from a CSV file (``t, x, y, z[, roll, pitch, yaw]`` per row,
  times increasing, seconds and metres and radians), linear between them (orientation by ``pin.interpolate``
  on SE(3)), held after the last.
* :class:`MovingTarget`: a pose that something else sets while the controller runs (a viewer's sliders).
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...validation import positive_float


def pose_from_xyz_rpy(xyz, rpy=(0.0, 0.0, 0.0)) -> pin.SE3:
    """The ``pin.SE3`` at position ``xyz`` [m] with roll, pitch, yaw ``rpy`` [rad] (``R = Rz Ry Rx``)."""
    return pin.SE3(pin.rpy.rpyToMatrix(*np.asarray(rpy, dtype=float)), np.asarray(xyz, dtype=float))


def parse_pose(text: str, orientation: np.ndarray | None = None) -> pin.SE3:
    """``"x,y,z"`` or ``"x,y,z,roll,pitch,yaw"`` [m, rad] as a ``pin.SE3``; without the angles the
    rotation is ``orientation`` (3, 3) (default the identity).

    Raises:
        InvalidParameter: not 3 or 6 finite numbers.
    """
    try:
        vals = [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        vals = []
    if len(vals) not in (3, 6) or not all(math.isfinite(v) for v in vals):
        raise InvalidParameter("target pose", text, "x,y,z [m] or x,y,z,roll,pitch,yaw [m, rad]: 3 or 6 finite numbers")
    if len(vals) == 6:
        return pose_from_xyz_rpy(vals[:3], vals[3:])
    R = np.eye(3) if orientation is None else np.asarray(orientation, dtype=float)
    return pin.SE3(R.copy(), np.array(vals))


class Target:
    """A target pose as a function of time (see the module)."""

    #: a short name for reports
    kind = "target"

    def pose_at(self, t: float) -> pin.SE3:
        raise NotImplementedError

    def poses(self, t0: float, dt: float, count: int) -> np.ndarray:
        """The target at ``t0 + k dt``, ``k = 0 .. count - 1``, as homogeneous matrices (count, 4, 4)."""
        return np.stack([self.pose_at(t0 + k * dt).homogeneous for k in range(count)])

    @property
    def moves(self) -> bool:
        """Whether the target can change with time."""
        return True

    def describe(self) -> str:
        return self.kind


class PoseTarget(Target):
    """One fixed pose."""

    kind = "pose"

    def __init__(self, pose: pin.SE3):
        if not isinstance(pose, pin.SE3):
            raise InvalidParameter("pose", type(pose).__name__, "a pinocchio.SE3")
        self.pose = pose.copy()
        self._H = self.pose.homogeneous

    def pose_at(self, t: float) -> pin.SE3:
        return self.pose.copy()

    def poses(self, t0: float, dt: float, count: int) -> np.ndarray:
        return np.broadcast_to(self._H, (count, 4, 4)).copy()

    @property
    def moves(self) -> bool:
        return False

    def describe(self) -> str:
        p = self.pose.translation
        rpy = pin.rpy.matrixToRpy(self.pose.rotation)
        return (f"pose at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m, roll/pitch/yaw "
                f"({rpy[0]:.3f}, {rpy[1]:.3f}, {rpy[2]:.3f}) rad")


def _plane_axes(normal) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal axes (3,) spanning the plane of ``normal``: x first when it lies in the plane."""
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise InvalidParameter("plane normal", np.asarray(normal).tolist(), "3 finite numbers, not all zero")
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = a - (a @ n) * n
    a /= np.linalg.norm(a)
    return a, np.cross(n, a)


class _PlanarPath(Target):
    """A periodic planar path of the tool's position about ``centre``, the orientation held."""

    def __init__(self, centre, size: float, period: float, rotation=None, normal=(0.0, 0.0, 1.0)):
        c = np.asarray(centre, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise InvalidParameter("centre", np.asarray(centre).tolist(), "3 finite numbers [m]")
        self.centre = c
        self.size = positive_float(size, "size")
        self.period = positive_float(period, "period")
        self.rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float).copy()
        self.axes = _plane_axes(normal)

    def offset(self, phase):
        """The in-plane coordinates ``(a, b)`` [1, in units of ``size``] at ``phase`` [rad] (arrays too)."""
        raise NotImplementedError

    def pose_at(self, t: float) -> pin.SE3:
        a, b = self.offset(2.0 * math.pi * t / self.period)
        return pin.SE3(self.rotation.copy(), self.centre + self.size * (a * self.axes[0] + b * self.axes[1]))

    def poses(self, t0: float, dt: float, count: int) -> np.ndarray:
        a, b = self.offset(2.0 * np.pi * (t0 + dt * np.arange(count)) / self.period)
        H = np.zeros((count, 4, 4))
        H[:, :3, :3] = self.rotation
        H[:, :3, 3] = self.centre + self.size * (a[:, None] * self.axes[0] + b[:, None] * self.axes[1])
        H[:, 3, 3] = 1.0
        return H

    def describe(self) -> str:
        c = self.centre
        return (f"{self.kind} of size {self.size:g} m, period {self.period:g} s, about ({c[0]:.4f}, {c[1]:.4f}, "
                f"{c[2]:.4f}) m")


class CirclePath(_PlanarPath):
    """A circle of radius ``size`` [m] about ``centre`` (3,) [m], one turn per ``period`` [s]."""

    kind = "circle"

    def offset(self, phase):
        return np.cos(phase), np.sin(phase)


class Figure8Path(_PlanarPath):
    """A figure eight of half width ``size`` [m] about ``centre`` [m], once per ``period`` [s]."""

    kind = "figure8"

    def offset(self, phase):
        return np.sin(phase), 0.5 * np.sin(2.0 * phase)


class WaypointPath(Target):
    """Waypoints at increasing times, linear in between on SE(3), held after the last (see the module).

    Args:
        times: (K,) [s], strictly increasing; poses: K ``pin.SE3``.
    """

    kind = "waypoints"

    def __init__(self, times, poses):
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or len(t) < 1 or len(poses) != len(t) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InvalidParameter("waypoint times", np.asarray(times).tolist(),
                                   "one strictly increasing finite time [s] per waypoint")
        self.times, self.waypoints = t, [p.copy() for p in poses]

    @classmethod
    def from_csv(cls, path: str | os.PathLike, orientation: np.ndarray | None = None) -> WaypointPath:
        """Read ``t, x, y, z[, roll, pitch, yaw]`` rows (a header line of names is skipped).

        Raises:
            InvalidParameter: no such file, or a row that is not 4 or 7 numbers.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise InvalidParameter("--track", path, "circle, figure8 or a CSV file of t,x,y,z[,roll,pitch,yaw] rows")
        times, poses = [], []
        with open(path, encoding="utf-8") as fh:
            for n, line in enumerate(fh, start=1):
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                cells = [c.strip() for c in line.split(",")]
                try:
                    vals = [float(c) for c in cells]
                except ValueError:
                    if not times:  # a header
                        continue
                    raise InvalidParameter(f"{path}:{n}", line, "t,x,y,z[,roll,pitch,yaw] numbers") from None
                if len(vals) not in (4, 7):
                    raise InvalidParameter(f"{path}:{n}", line, "t,x,y,z or t,x,y,z,roll,pitch,yaw")
                times.append(vals[0])
                poses.append(parse_pose(",".join(map(repr, vals[1:])), orientation))
        if not times:
            raise InvalidParameter("--track", path, "a CSV file with at least one waypoint row")
        return cls(times, poses)

    def pose_at(self, t: float) -> pin.SE3:
        ts = self.times
        if t <= ts[0]:
            return self.waypoints[0].copy()
        if t >= ts[-1]:
            return self.waypoints[-1].copy()
        i = int(np.searchsorted(ts, t, side="right")) - 1
        s = (t - ts[i]) / (ts[i + 1] - ts[i])
        a, b = self.waypoints[i], self.waypoints[i + 1]
        return a * pin.exp6(s * pin.log6(a.actInv(b)))

    def describe(self) -> str:
        return f"{len(self.times)} waypoints over {self.times[-1] - self.times[0]:g} s"


class MovingTarget(Target):
    """A pose that another thread sets (:meth:`set`) while the controller reads it (thread-safe)."""

    kind = "moving"

    def __init__(self, pose: pin.SE3):
        self._lock = threading.Lock()
        self._pose = pose.copy()

    def set(self, pose: pin.SE3) -> None:
        with self._lock:
            self._pose = pose.copy()

    def pose_at(self, t: float) -> pin.SE3:
        with self._lock:
            return self._pose.copy()

    def poses(self, t0: float, dt: float, count: int) -> np.ndarray:
        return np.broadcast_to(self.pose_at(t0).homogeneous, (count, 4, 4)).copy()
