"""Markers drawn beside a robot: a goal ghost, points (e.g. a stance contact), arrows (a force),
coordinate frames (an arm's target) and paths (where a tool went).

A point or arrow is either constant (shape ``(3,)``) or a time series with one row per
sample of the trajectory it accompanies (shape ``(T, 3)``, the same ``T`` as the ``times``
given to :func:`~nvc_pin.viz.recording.record_html`); a triad likewise takes one pose
``(4, 4)`` or ``(T, 4, 4)``. Each marker's node holds a rigid transform; an arrow's shaft and
head are children that are scaled and moved along the node's local y axis (three.js
cylinders and cones are y-aligned). A path is drawn whole and does not move.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import meshcat
import meshcat.geometry as mg
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import VisualizationError

Color = tuple[float, float, float]


def _rgb_int(color: Sequence[float]) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in color[:3])
    return (r << 16) | (g << 8) | b


@dataclass
class PointMarker:
    """A sphere at a world point.

    Attributes:
        name: node name (unique among the markers).
        positions: ``(3,)`` or ``(T, 3)`` world positions [m].
        color: RGB in [0, 1].
        radius: sphere radius [m].
    """

    name: str
    positions: npt.ArrayLike
    color: Color = (0.1, 0.75, 0.3)
    radius: float = 0.03


@dataclass
class ArrowMarker:
    """An arrow ``origin -> origin + scale * vector``.

    Attributes:
        name: node name (unique among the markers).
        origins: ``(3,)`` or ``(T, 3)`` world tail positions [m].
        vectors: ``(3,)`` or ``(T, 3)`` vectors in their own unit (e.g. [N]).
        scale: drawn length per unit of ``vectors`` [m / unit].
        color: RGB in [0, 1].
        radius: shaft radius [m].
    """

    name: str
    origins: npt.ArrayLike
    vectors: npt.ArrayLike
    scale: float = 1.0
    color: Color = (0.85, 0.1, 0.6)
    radius: float = 0.01


@dataclass
class TriadMarker:
    """A coordinate frame drawn as three lines from its origin: x red, y green, z blue.

    Attributes:
        name: node name (unique among the markers).
        poses: ``(4, 4)`` or ``(T, 4, 4)`` world transforms [m] (rotation orthonormal).
        scale: length of each axis [m].
    """

    name: str
    poses: npt.ArrayLike
    scale: float = 0.1


@dataclass
class PathMarker:
    """A polyline through world points, drawn whole (it does not change over the animation).

    Attributes:
        name: node name (unique among the markers).
        points: ``(N, 3)`` world points [m], in order, ``N >= 2``.
        color: RGB in [0, 1].
    """

    name: str
    points: npt.ArrayLike
    color: Color = (1.0, 0.55, 0.0)


@dataclass
class Markers:
    """Everything drawn beside the robot.

    Attributes:
        goal_q: a goal configuration ``(nq,)`` drawn as a translucent ghost of the robot.
        goal_color: RGBA of the ghost.
        points, arrows, triads, paths: the point, arrow, coordinate-frame and path markers.
    """

    goal_q: npt.ArrayLike | None = None
    goal_color: tuple[float, float, float, float] = (0.2, 0.8, 0.3, 0.3)
    points: Sequence[PointMarker] = field(default_factory=list)
    arrows: Sequence[ArrowMarker] = field(default_factory=list)
    triads: Sequence[TriadMarker] = field(default_factory=list)
    paths: Sequence[PathMarker] = field(default_factory=list)


def triad_object(scale: float) -> mg.LineSegments:
    """Three line segments of length ``scale`` [m] along x (red), y (green), z (blue)."""
    if not (np.isfinite(scale) and scale > 0):
        raise VisualizationError(f"triad scale = {scale!r} is invalid; expected a positive length [m]")
    return mg.triad(float(scale))


def polyline_object(points: npt.ArrayLike, color: Sequence[float], what: str = "path") -> mg.Line:
    """A line through ``points`` ``(N, 3)`` [m] (``N >= 2``, finite) in one colour."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise VisualizationError(f"{what} has shape {pts.shape}; expected (N, 3) points with N >= 2")
    if not np.all(np.isfinite(pts)):
        raise VisualizationError(f"{what} holds NaN or infinite entries")
    return mg.Line(mg.PointsGeometry(pts.T.astype(np.float32)), mg.LineBasicMaterial(color=_rgb_int(color)))


def pose_series(poses: npt.ArrayLike, n_samples: int, what: str) -> np.ndarray:
    """``(n_samples, 7)`` rows ``(x, y, z, qx, qy, qz, qw)`` from one ``(4, 4)`` pose or ``(n_samples, 4, 4)``.

    Consecutive quaternions are put in the same hemisphere, so that interpolating the rows
    (then normalising) turns the short way.
    """
    arr = np.asarray(poses, dtype=float)
    if arr.shape == (4, 4):
        arr = np.broadcast_to(arr, (n_samples, 4, 4))
    if arr.shape != (n_samples, 4, 4):
        raise VisualizationError(f"{what} has shape {arr.shape}; expected (4, 4) or ({n_samples}, 4, 4)")
    if not np.all(np.isfinite(arr)):
        raise VisualizationError(f"{what} holds NaN or infinite entries")
    rows = np.empty((n_samples, 7))
    for k, M in enumerate(arr):
        R = M[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) <= 0:
            raise VisualizationError(f"{what}[{k}] has a rotation block that is not a rotation matrix")
        quat = pin.Quaternion(R).normalized().coeffs()
        if k and quat @ rows[k - 1, 3:] < 0:
            quat = -quat
        rows[k, :3], rows[k, 3:] = M[:3, 3], quat
    return rows


def pose_matrix(row: np.ndarray) -> np.ndarray:
    """The (4, 4) transform of a ``(x, y, z, qx, qy, qz, qw)`` row (the quaternion normalised)."""
    T = np.eye(4)
    q = row[3:] / np.linalg.norm(row[3:])
    T[:3, :3] = pin.Quaternion(q[3], q[0], q[1], q[2]).matrix()
    T[:3, 3] = row[:3]
    return T


def series(values: npt.ArrayLike, n_samples: int, what: str) -> np.ndarray:
    """A ``(n_samples, 3)`` array from a constant ``(3,)`` or a ``(n_samples, 3)`` series."""
    arr = np.asarray(values, dtype=float)
    if arr.shape == (3,):
        return np.tile(arr, (n_samples, 1))
    if arr.shape != (n_samples, 3):
        raise VisualizationError(f"{what} has shape {arr.shape}; expected (3,) or ({n_samples}, 3)")
    if not np.all(np.isfinite(arr)):
        raise VisualizationError(f"{what} holds NaN or infinite entries")
    return arr


def load_markers(viewer: meshcat.Visualizer, markers: Markers, root: str = "markers") -> None:
    """Create the point and arrow nodes under ``root`` (the ghost is loaded separately)."""
    names = [m.name for m in [*markers.points, *markers.arrows, *markers.triads, *markers.paths]]
    if len(set(names)) != len(names):
        raise VisualizationError(f"marker names must be unique; got {names}")
    for p in markers.points:
        viewer[f"{root}/{p.name}"].set_object(mg.Sphere(p.radius), mg.MeshLambertMaterial(color=_rgb_int(p.color)))
    for a in markers.arrows:
        mat = mg.MeshLambertMaterial(color=_rgb_int(a.color))
        viewer[f"{root}/{a.name}/shaft"].set_object(mg.Cylinder(1.0, a.radius), mat)
        viewer[f"{root}/{a.name}/head"].set_object(mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=2.5 * a.radius), mat)
    for t in markers.triads:
        viewer[f"{root}/{t.name}"].set_object(triad_object(t.scale))
    for p in markers.paths:
        viewer[f"{root}/{p.name}"].set_object(polyline_object(p.points, p.color, f"path {p.name!r} points"))


def arrow_pose(origin: np.ndarray, vector: np.ndarray, scale: float,
               radius: float) -> tuple[np.ndarray, dict[str, list[float]], dict[str, list[float]]]:
    """Node transform and the shaft/head ``position``/``scale`` properties of one arrow.

    Returns:
        ``(T, shaft, head)``: ``T`` (4, 4) puts the node's y axis along ``vector`` at
        ``origin``; ``shaft`` and ``head`` map ``"position"`` and ``"scale"`` to 3-lists in
        the node frame. The head is ``6 * radius`` long (shorter for a short arrow).
    """
    length = float(np.linalg.norm(vector)) * scale
    T = np.eye(4)
    T[:3, 3] = origin
    if length > 1e-9:
        T[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), vector / np.linalg.norm(vector)).matrix()
    head_len = min(6.0 * radius, 0.5 * length)
    shaft_len = max(length - head_len, 1e-6)
    tiny = 1e-6
    shaft = {"position": [0.0, 0.5 * shaft_len, 0.0], "scale": [1.0, shaft_len, 1.0]}
    head = {"position": [0.0, shaft_len + 0.5 * head_len, 0.0], "scale": [1.0, max(head_len, tiny), 1.0]}
    if length <= 1e-9:
        shaft["scale"] = head["scale"] = [tiny, tiny, tiny]
    return T, shaft, head


def marker_frames(markers: Markers, values: dict[str, np.ndarray], k: int, root: str = "markers"):
    """Yield ``(path, transform or None, {property: value})`` for every marker at sample ``k``.

    ``values`` maps ``name`` (points) and ``name/origins``, ``name/vectors`` (arrows) to
    their ``(T, 3)`` series and ``name/pose`` (triads) to its ``(T, 7)`` series, as made by
    :func:`marker_series`. Paths do not move and yield nothing.
    """
    for p in markers.points:
        T = np.eye(4)
        T[:3, 3] = values[p.name][k]
        yield f"{root}/{p.name}", T, {}
    for a in markers.arrows:
        T, shaft, head = arrow_pose(values[f"{a.name}/origins"][k], values[f"{a.name}/vectors"][k], a.scale, a.radius)
        yield f"{root}/{a.name}", T, {}
        yield f"{root}/{a.name}/shaft", None, shaft
        yield f"{root}/{a.name}/head", None, head
    for t in markers.triads:
        yield f"{root}/{t.name}", pose_matrix(values[f"{t.name}/pose"][k]), {}


def marker_series(markers: Markers, n_samples: int) -> dict[str, np.ndarray]:
    """Every moving marker's series: positions ``(n_samples, 3)``, poses ``(n_samples, 7)`` (see
    :func:`marker_frames`)."""
    out: dict[str, np.ndarray] = {}
    for p in markers.points:
        out[p.name] = series(p.positions, n_samples, f"point {p.name!r} positions")
    for a in markers.arrows:
        out[f"{a.name}/origins"] = series(a.origins, n_samples, f"arrow {a.name!r} origins")
        out[f"{a.name}/vectors"] = series(a.vectors, n_samples, f"arrow {a.name!r} vectors")
    for t in markers.triads:
        out[f"{t.name}/pose"] = pose_series(t.poses, n_samples, f"triad {t.name!r} poses")
    return out
