"""Robots that ship with nvc_pin (``urdf/``) and with the ``example-robot-data`` package.

``example-robot-data`` 6 ships its URDFs and meshes as data under the installed
``cmeel.prefix/share/example-robot-data/robots`` with no Python module; this module
finds them through the package's installed file list.
"""

from __future__ import annotations

import os
from functools import lru_cache
from importlib import metadata

from .exceptions import RobotNotFound

#: name -> (URDF path under the robots folder, floating base)
EXAMPLE_ROBOTS: dict[str, tuple[str, bool]] = {
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", False),
    "double_pendulum_continuous": ("double_pendulum_description/urdf/double_pendulum_continuous.urdf", False),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", False),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", False),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", False),
    "panda": ("panda_description/urdf/panda.urdf", False),
    "talos_arm": ("talos_data/robots/talos_left_arm.urdf", False),
    "talos": ("talos_data/robots/talos_reduced.urdf", True),
    "talos_full": ("talos_data/robots/talos_full_v2.urdf", True),
    "solo12": ("solo_description/robots/solo12.urdf", True),
    "hyq": ("hyq_description/robots/hyq_no_sensors.urdf", True),
    "anymal": ("anymal_c_simple_description/urdf/anymal.urdf", True),
}


def project_urdf(name: str) -> str:
    """Path of a URDF shipped in nvc_pin's ``urdf/`` folder, e.g. ``"cartpole"``."""
    here = os.path.dirname(os.path.abspath(__file__))
    for folder in (os.path.join(here, "urdf"), os.path.join(os.path.dirname(here), "urdf")):
        path = os.path.join(folder, f"{name}.urdf")
        if os.path.isfile(path):
            return path
    raise RobotNotFound(name, list(bundled_robot_names()) + list(EXAMPLE_ROBOTS))


def bundled_robot_names() -> list[str]:
    """Names of the URDFs in nvc_pin's own ``urdf/`` folder."""
    here = os.path.dirname(os.path.abspath(__file__))
    names: set[str] = set()
    for folder in (os.path.join(here, "urdf"), os.path.join(os.path.dirname(here), "urdf")):
        if os.path.isdir(folder):
            names.update(f[:-5] for f in os.listdir(folder) if f.endswith(".urdf"))
    return sorted(names)


@lru_cache(maxsize=1)
def example_robot_data_dir() -> str:
    """The installed ``example-robot-data/robots`` folder."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise RobotNotFound("example-robot-data", ["pip install example-robot-data"]) from None
    for f in dist.files or []:
        parts = str(f).replace("\\", "/").split("/")
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            return os.path.join(str(dist.locate_file("")), *parts[: i + 1])
    raise RobotNotFound("example-robot-data", ["a package install that ships share/example-robot-data/robots"])


def example_robot_urdf(name: str) -> tuple[str, str, bool]:
    """``(urdf_path, package_dir, floating_base)`` of an example-robot-data robot."""
    if name not in EXAMPLE_ROBOTS:
        raise RobotNotFound(name, EXAMPLE_ROBOTS)
    rel, floating = EXAMPLE_ROBOTS[name]
    root = example_robot_data_dir()
    path = os.path.join(root, rel)
    if not os.path.isfile(path):
        raise RobotNotFound(name, [n for n, (r, _) in EXAMPLE_ROBOTS.items() if os.path.isfile(os.path.join(root, r))])
    # package://example-robot-data/robots/... resolves against the folder that holds it
    return path, os.path.dirname(os.path.dirname(root)), floating
