"""Robots that ship with nvc_pin (``nvc_pin/urdf/``) and with the ``example-robot-data`` package.

``example-robot-data`` 6 ships its URDFs and meshes as data under the installed
``cmeel.prefix/share/example-robot-data/robots`` with no Python module; this module
finds them through the package's installed file list. :func:`fixed_base_arms` scans that
folder for the fixed-base arms (see :func:`arm_structure` for the rule).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections import defaultdict
from functools import lru_cache
from importlib import metadata
from typing import NamedTuple

from ..exceptions import RobotNotFound

#: name -> (URDF path under the robots folder, floating base). The floating flags follow
#: example-robot-data's own loaders (``robots_loader.py``: ``free_flyer``); names follow them too
#: where they have one.
EXAMPLE_ROBOTS: dict[str, tuple[str, bool]] = {
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", False),
    "double_pendulum_continuous": ("double_pendulum_description/urdf/double_pendulum_continuous.urdf", False),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", False),
    "ur3_gripper": ("ur_description/urdf/ur3_gripper.urdf", False),
    "ur3_limited": ("ur_description/urdf/ur3_joint_limited_robot.urdf", False),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", False),
    "ur5_gripper": ("ur_description/urdf/ur5_gripper.urdf", False),
    "ur5_limited": ("ur_description/urdf/ur5_joint_limited_robot.urdf", False),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", False),
    "ur10_limited": ("ur_description/urdf/ur10_joint_limited_robot.urdf", False),
    "panda": ("panda_description/urdf/panda.urdf", False),
    "panda_collision": ("panda_description/urdf/panda_collision.urdf", False),
    "kinova": ("kinova_description/robots/kinova.urdf", False),
    "z1": ("z1_description/urdf/z1.urdf", False),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", False),
    "so100": ("so_arm_description/urdf/so100.urdf", False),
    "so101": ("so_arm_description/urdf/so101.urdf", False),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf", False),
    "talos_arm": ("talos_data/robots/talos_left_arm.urdf", False),
    "hextilt": ("hextilt_description/urdf/hextilt_flying_arm_5.urdf", True),
    "borinot": ("borinot_description/urdf/borinot_flying_arm_2.urdf", True),
    "talos": ("talos_data/robots/talos_reduced.urdf", True),
    "talos_full": ("talos_data/robots/talos_full_v2.urdf", True),
    "solo12": ("solo_description/robots/solo12.urdf", True),
    "hyq": ("hyq_description/robots/hyq_no_sensors.urdf", True),
    "anymal": ("anymal_c_simple_description/urdf/anymal.urdf", True),
}


#: the URDFs that ship inside the package (``nvc_pin/urdf``, installed with it)
URDF_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "urdf")


def project_urdf(name: str) -> str:
    """Path of a URDF shipped in the package's ``urdf/`` folder (:data:`URDF_DIR`), e.g. ``"cartpole"``."""
    path = os.path.join(URDF_DIR, f"{name}.urdf")
    if os.path.isfile(path):
        return path
    raise RobotNotFound(name, list(bundled_robot_names()) + list(EXAMPLE_ROBOTS))


def bundled_robot_names() -> list[str]:
    """Names of the URDFs in nvc_pin's own ``urdf/`` folder."""
    here = os.path.dirname(URDF_DIR)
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


#: URDF joint types of a flat configuration space (what the reach and the feedback rollout need).
FLAT_URDF_JOINTS = frozenset({"revolute", "continuous", "prismatic"})
#: Fewest rotations in an arm's chain; most moving joints in one end-effector branch (fingers).
ARM_MIN_ROTATIONS = 3
ARM_MAX_BRANCH_JOINTS = 2


class ArmStructure(NamedTuple):
    """The kinematic structure :func:`arm_structure` reads from a URDF.

    Attributes:
        chain: the moving joints' types from the root along the serial chain, up to the first
            link where the moving joints branch.
        branches: moving joints of each branch after that link.
        types: every moving joint's URDF type.
    """

    chain: tuple[str, ...]
    branches: tuple[int, ...]
    types: tuple[str, ...]

    @property
    def is_arm(self) -> bool:
        """A fixed-base arm: only revolute, continuous and prismatic joints; a serial chain of at
        least :data:`ARM_MIN_ROTATIONS` rotations from the root; and after it only end-effector
        branches (fingers) of at most :data:`ARM_MAX_BRANCH_JOINTS` moving joints each. Legged
        robots, humanoids, hands and mobile manipulators branch at (or near) the root and fail
        the chain test."""
        rotations = sum(t in ("revolute", "continuous") for t in self.chain)
        return (bool(self.types) and set(self.types) <= FLAT_URDF_JOINTS and rotations >= ARM_MIN_ROTATIONS
                and all(b <= ARM_MAX_BRANCH_JOINTS for b in self.branches))


def arm_structure(path: str) -> ArmStructure:
    """The :class:`ArmStructure` of the URDF at ``path`` (an unparsable file: no joints)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return ArmStructure((), (), ())
    kids: dict[str, list[tuple[str, str]]] = defaultdict(list)
    children = set()
    types = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        kind = joint.get("type", "")
        kids[parent.get("link")].append((child.get("link"), kind))
        children.add(child.get("link"))
        if kind != "fixed":
            types.append(kind)
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        return ArmStructure((), (), tuple(types))

    def moving(link: str) -> int:
        return sum((kind != "fixed") + moving(c) for c, kind in kids[link])

    link, chain = roots[0], []
    while True:
        live = [(c, kind) for c, kind in kids[link] if moving(c) + (kind != "fixed") > 0]
        if len(live) != 1:
            break
        link, kind = live[0]
        if kind != "fixed":
            chain.append(kind)
    branches = tuple(moving(c) + (kind != "fixed") for c, kind in kids[link] if moving(c) + (kind != "fixed") > 0)
    return ArmStructure(tuple(chain), branches, tuple(types))


def fixed_base_arms() -> list[tuple[str, str]]:
    """``(name, urdf_path)`` of every fixed-base arm in the installed example-robot-data, sorted by name.

    Every URDF under :func:`example_robot_data_dir` whose :func:`arm_structure` is an arm, except
    the robots whose example-robot-data loader gives them a floating base (the flying arms
    ``hextilt`` and ``borinot``: a serial arm under a drone). The name is the
    :data:`EXAMPLE_ROBOTS` name of the file, else the file's stem.
    """
    root = example_robot_data_dir()
    by_path = {rel: (name, floating) for name, (rel, floating) in EXAMPLE_ROBOTS.items()}
    out = []
    for folder, _, files in os.walk(root):
        for f in files:
            if not f.endswith(".urdf"):
                continue
            path = os.path.join(folder, f)
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            name, floating = by_path.get(rel, (f[:-5], False))
            if not floating and arm_structure(path).is_arm:
                out.append((name, path))
    return sorted(out)
