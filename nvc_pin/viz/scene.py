"""A robot's visual geometry in a Meshcat scene: loading, world placements, camera framing.

Meshcat's world is z-up like Pinocchio's, so a geometry's world placement ``oMg`` (from
forward kinematics) is its Meshcat transform; the mesh scale is applied as a separate
``scale`` so that animations can key pure rigid motions. The camera of meshcat 0.3.2
sits in ``/Cameras/default/rotated/<object>``, whose frame is y-up: a camera offset
``(x, y, z)`` in the world is set as ``position = [x, z, -y]`` there, and the orbit
target is the origin of ``/Cameras/default``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import meshcat
import meshcat.transformations as mtf
import numpy as np
import numpy.typing as npt
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from ..exceptions import VisualizationError

#: Default viewing direction, from the scene centre towards the camera (world frame):
#: in front (-y), a little to the right (+x) and above (+z).
VIEW_DIRECTION = (0.45, -1.0, 0.4)
#: Vertical field of view of meshcat's default camera [deg], and the aspect ratio assumed
#: when framing (a browser window is at least this wide).
CAMERA_FOV_DEG = 75.0
CAMERA_ASPECT = 1.5


def visual_model_of(robot: object) -> pin.GeometryModel:
    """The robot's visual geometry, or :class:`VisualizationError` if it has none."""
    visual = getattr(robot, "visual_model", None)
    if visual is None or len(visual.geometryObjects) == 0:
        raise VisualizationError(
            f"robot {getattr(robot, 'name', '?')!r} has no visual geometry; load it with "
            "Robot.from_urdf(..., load_visuals=True) from a URDF that has <visual> elements"
        )
    return visual


def geometry_transforms(
    model: pin.Model, visual_model: pin.GeometryModel, q: npt.ArrayLike,
    data: pin.Data | None = None, geom_data: pin.GeometryData | None = None,
) -> np.ndarray:
    """World placements of every visual geometry at configuration ``q``.

    Args:
        model: the kinematic model.
        visual_model: its visual geometry.
        q: configuration, shape ``(nq,)``.
        data, geom_data: scratch objects to reuse across calls (made if ``None``).

    Returns:
        ``(n_geometries, 4, 4)`` homogeneous transforms ``oMg`` [m], without mesh scale,
        in ``visual_model.geometryObjects`` order.
    """
    data = model.createData() if data is None else data
    geom_data = visual_model.createData() if geom_data is None else geom_data
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, visual_model, geom_data)
    return np.array([m.homogeneous for m in geom_data.oMg])


@dataclass
class LoadedRobot:
    """A robot loaded into a viewer under ``root``.

    Attributes:
        viewer: the Meshcat visualizer it is drawn in.
        root: its node name, e.g. ``"robot"`` (paths are ``root/visuals/<geometry>``).
        paths: node path of each visual geometry, relative to ``viewer``.
        model, visual_model: the models the transforms come from.
    """

    viewer: meshcat.Visualizer
    root: str
    paths: list[str]
    model: pin.Model
    visual_model: pin.GeometryModel
    _data: pin.Data = field(init=False, repr=False)
    _geom_data: pin.GeometryData = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._data = self.model.createData()
        self._geom_data = self.visual_model.createData()

    def transforms(self, q: npt.ArrayLike) -> np.ndarray:
        """``(n_geometries, 4, 4)`` world placements at ``q`` (see :func:`geometry_transforms`)."""
        return geometry_transforms(self.model, self.visual_model, q, self._data, self._geom_data)

    def display(self, q: npt.ArrayLike) -> None:
        """Place the robot at configuration ``q`` (mesh scale included)."""
        for path, g, T in zip(self.paths, self.visual_model.geometryObjects, self.transforms(q)):
            self.viewer[path].set_transform(T @ np.diag([*g.meshScale, 1.0]))


def load_robot(viewer: meshcat.Visualizer, robot: object, root: str = "robot",
               color: Sequence[float] | None = None, show_fixed: bool = True) -> LoadedRobot:
    """Load the robot's visual model into ``viewer`` under the node ``root``.

    Args:
        viewer: a connected Meshcat visualizer (e.g. from :class:`MeshcatServer`).
        robot: anything with ``.model`` and ``.visual_model`` (an :class:`nvc_pin.model.robot.Robot`).
        root: node name; load a second copy under another name for a ghost.
        color: RGBA in [0, 1] overriding the URDF colours (alpha < 1 makes it transparent).
        show_fixed: also show geometry fixed to the world (a ghost hides its copy of the rail).

    Returns:
        The :class:`LoadedRobot`, displayed at the neutral configuration.
    """
    visual = visual_model_of(robot)
    viz = MeshcatVisualizer(robot.model, None, visual)
    viz.initViewer(viewer=viewer)
    viz.loadViewerModel(rootNodeName=root, visual_color=None if color is None else list(color))
    paths = [f"{root}/visuals/{g.name}" for g in visual.geometryObjects]
    loaded = LoadedRobot(viewer, root, paths, robot.model, visual)
    loaded.display(pin.neutral(robot.model))
    if not show_fixed:
        for path, g in zip(paths, visual.geometryObjects):
            if g.parentJoint == 0:
                viewer[path].set_property("visible", False)
    return loaded


def _local_corners(g: pin.GeometryObject) -> np.ndarray:
    """The 8 corners of a geometry's local bounding box [m], mesh scale applied, ``(8, 3)``."""
    geom = g.geometry
    try:
        geom.computeLocalAABB()
        lo, hi = np.asarray(geom.aabb_local.min_), np.asarray(geom.aabb_local.max_)
    except (AttributeError, RuntimeError):  # a geometry without a bounding box counts as a point
        lo = hi = np.zeros(3)
    lo, hi = lo * g.meshScale, hi * g.meshScale
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def frame_boxes(model: pin.Model, visual_model: pin.GeometryModel, qs: np.ndarray,
                moving_only: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """World bounding box of the visual geometry at each configuration of ``qs`` ``(T, nq)``.

    Args:
        moving_only: ignore geometry fixed to the world (a 6 m rail should not set the
            zoom) unless nothing moves.

    Returns:
        ``(lower, upper)`` corners [m], each shape ``(T, 3)``.
    """
    objs = list(visual_model.geometryObjects)
    keep = [i for i, g in enumerate(objs) if g.parentJoint != 0] if moving_only else []
    keep = keep or list(range(len(objs)))
    corners = [_local_corners(objs[i]) for i in keep]
    data, geom_data = model.createData(), visual_model.createData()
    lo, hi = np.empty((len(qs), 3)), np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        Ts = geometry_transforms(model, visual_model, q, data, geom_data)
        pts = np.vstack([c @ Ts[i][:3, :3].T + Ts[i][:3, 3] for i, c in zip(keep, corners)])
        lo[k], hi[k] = pts.min(axis=0), pts.max(axis=0)
    return lo, hi


def scene_bounds(model: pin.Model, visual_model: pin.GeometryModel, qs: np.ndarray,
                 moving_only: bool = True, max_samples: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """World bounding box swept by the visual geometry over configurations ``qs``.

    Args:
        model, visual_model: the robot.
        qs: configurations, shape ``(T, nq)``; at most ``max_samples`` evenly spaced are used.
        moving_only: see :func:`frame_boxes`.

    Returns:
        ``(lower, upper)`` corners [m], each shape ``(3,)``.
    """
    idx = np.unique(np.linspace(0, len(qs) - 1, min(len(qs), max_samples)).round().astype(int))
    lo, hi = frame_boxes(model, visual_model, qs[idx], moving_only)
    return lo.min(axis=0), hi.max(axis=0)


def frame_camera(viewer: meshcat.Visualizer, lower: npt.ArrayLike, upper: npt.ArrayLike,
                 direction: Sequence[float] = VIEW_DIRECTION, margin: float = 1.05) -> np.ndarray:
    """Aim meshcat's default camera at a world box so that all of it is in view.

    Args:
        viewer: the visualizer.
        lower, upper: corners of the box to frame [m].
        direction: from the box centre towards the camera (world frame, any length).
        margin: extra room around the box (1 = touching the image border).

    Returns:
        The camera position in the world [m].
    """
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    center = 0.5 * (lo + hi)
    back = np.asarray(direction, float) / np.linalg.norm(direction)  # camera looks along -back
    right = np.cross(np.array([0.0, 0.0, 1.0]), back)
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.cross(back, right)
    tan_v = np.tan(np.radians(CAMERA_FOV_DEG) / 2.0)
    tan_h = tan_v * CAMERA_ASPECT
    half = 0.5 * (hi - lo)
    dist = 0.1
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                c = half * (sx, sy, sz)
                need = c @ back + max(abs(c @ right) / tan_h, abs(c @ up) / tan_v)
                dist = max(dist, need)
    offset = margin * dist * back
    viewer["/Cameras/default"].set_transform(mtf.translation_matrix(center))
    viewer["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    return center + offset
