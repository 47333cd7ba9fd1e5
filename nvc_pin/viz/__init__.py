"""Meshcat viewing of nvc_pin robots: a loopback server, HTML recordings, live playback.

- :class:`MeshcatServer` (``server``): a private Meshcat server on 127.0.0.1 that dies with the run.
- :func:`load_robot`, :func:`geometry_transforms`, :func:`frame_camera` (``scene``).
- :func:`record_html` (``recording``): one self-contained, offline HTML animation.
- :func:`play_live` (``live``): real-speed playback in a live viewer.
- :class:`Markers`, :class:`PointMarker`, :class:`ArrowMarker` (``markers``): goal ghost,
  points and arrows drawn beside the robot.
"""

from .live import play_live
from .markers import ArrowMarker, Markers, PointMarker
from .recording import DisplayMap, record_html, sample_frames
from .scene import LoadedRobot, frame_camera, geometry_transforms, load_robot, scene_bounds
from .server import MeshcatServer, ServerHandle, kill_all_servers

__all__ = [
    "ArrowMarker", "DisplayMap", "LoadedRobot", "Markers", "MeshcatServer", "PointMarker", "ServerHandle",
    "frame_camera", "geometry_transforms", "kill_all_servers", "load_robot", "play_live", "record_html",
    "sample_frames", "scene_bounds",
]
