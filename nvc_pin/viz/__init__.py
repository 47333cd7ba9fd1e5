"""Meshcat viewing of nvc_pin robots: a loopback server, HTML recordings, live playback, live controls.

- :class:`MeshcatServer` (``server``): a private Meshcat server on 127.0.0.1 that dies with the run.
- :func:`load_robot`, :func:`geometry_transforms`, :func:`frame_camera` (``scene``).
- :func:`record_html` (``recording``): one self-contained, offline HTML animation.
- :func:`play_live` (``live``): real-speed playback in a live viewer.
- :class:`Markers`, :class:`PointMarker`, :class:`ArrowMarker`, :class:`TriadMarker`,
  :class:`PathMarker` (``markers``): goal ghost, points, arrows, frames and paths drawn beside the robot.
- :class:`ControlPanel`, :class:`Slider`, :class:`Button` (``gui``): controls in the page whose
  input comes back to Python.
- :class:`TargetControls` (``controls``): sliders for an arm's target pose, pause and push buttons.
- :class:`ArmTaskView`, :func:`arm_task_markers` (``arm_view``): the target frame and the tool's
  and target's paths, live and in a recording.
"""

from .arm_view import ArmTaskView, arm_task_markers
from .controls import TargetControls
from .gui import Button, ControlEvent, ControlPanel, Slider
from .live import play_live
from .markers import ArrowMarker, Markers, PathMarker, PointMarker, TriadMarker
from .recording import DisplayMap, record_html, sample_frames
from .scene import LoadedRobot, frame_camera, geometry_transforms, load_robot, scene_bounds
from .server import MeshcatServer, ServerHandle, kill_all_servers

__all__ = [
    "ArmTaskView", "ArrowMarker", "Button", "ControlEvent", "ControlPanel", "DisplayMap", "LoadedRobot", "Markers",
    "MeshcatServer", "PathMarker", "PointMarker", "ServerHandle", "Slider", "TargetControls", "TriadMarker",
    "arm_task_markers", "frame_camera", "geometry_transforms", "kill_all_servers", "load_robot", "play_live",
    "record_html", "sample_frames", "scene_bounds",
]
