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

#: name -> (URDF path under the robots folder, floating base): every URDF of example-robot-data 6
#: that Pinocchio loads (its ``ur_description/urdf/ur3.urdf`` has no robot name and does not).
#: Names and floating flags follow example-robot-data's own loaders (``robots_loader.py``:
#: ``ROBOTS`` and each loader's ``free_flyer``), with three exceptions: ``ur3`` is
#: ``ur3_robot.urdf`` (the loader maps it to the UR5's file); ``so100`` and ``so101`` are fixed-base
#: arms (a newer loader gives them a free flyer, which a bolted arm does not have). Files without a
#: loader are named by their stem (``iris.urdf``, whose stem is the loader's name of
#: ``iris_simple.urdf``, is ``iris_rotors``) and take their family's flag.
EXAMPLE_ROBOTS: dict[str, tuple[str, bool]] = {
    "a1": ("a1_description/urdf/a1.urdf", True),
    "alex_nub_hands": ("alex_description/urdf/alex_nub_hands.urdf", False),
    "alex_psyonic_hands": ("alex_description/urdf/alex_psyonic_hands.urdf", False),
    "alex_sake_hands": ("alex_description/urdf/alex_sake_hands.urdf", False),
    "alexander": ("alexander_description/urdf/alexander_v1.lowerBodyOnly.urdf", True),
    "allegro_left_hand": ("allegro_hand_description/urdf/allegro_left_hand.urdf", False),
    "allegro_right_hand": ("allegro_hand_description/urdf/allegro_right_hand.urdf", False),
    "anymal": ("anymal_b_simple_description/robots/anymal.urdf", True),
    "anymal_c": ("anymal_c_simple_description/urdf/anymal.urdf", True),
    "anymal_kinova": ("anymal_b_simple_description/robots/anymal-kinova.urdf", True),
    "asr_twodof": ("asr_twodof_description/urdf/TwoDofs.urdf", False),
    "b1": ("b1_description/urdf/b1.urdf", True),
    "b1_z1": ("b1_description/urdf/b1-z1.urdf", True),
    "baxter": ("baxter_description/urdf/baxter.urdf", False),
    "bolt": ("bolt_description/robots/bolt.urdf", True),
    "borinot": ("borinot_description/urdf/borinot_flying_arm_2.urdf", True),
    "centauro": ("centauro_description/urdf/centauro.urdf", True),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", False),
    "double_pendulum_continuous": ("double_pendulum_description/urdf/double_pendulum_continuous.urdf", False),
    "double_pendulum_simple": ("double_pendulum_description/urdf/double_pendulum_simple.urdf", False),
    "finger_edu": ("finger_edu_description/robots/finger_edu.urdf", False),
    "g1": ("g1_description/urdf/g1_29dof_rev_1_0.urdf", True),
    "g1_with_hands": ("g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf", True),
    "go1": ("go1_description/urdf/go1.urdf", True),
    "go2": ("go2_description/urdf/go2.urdf", True),
    "hector": ("hector_description/robots/quadrotor_base.urdf", True),
    "hextilt": ("hextilt_description/urdf/hextilt_flying_arm_5.urdf", True),
    "human": ("human_description/robots/human.urdf", True),
    "hyq": ("hyq_description/robots/hyq_no_sensors.urdf", True),
    "icub": ("icub_description/robots/icub.urdf", True),
    "icub_reduced": ("icub_description/robots/icub_reduced.urdf", True),
    "iris": ("iris_description/robots/iris_simple.urdf", True),
    "iris_rotors": ("iris_description/robots/iris.urdf", True),
    "kinova": ("kinova_description/robots/kinova.urdf", False),
    "laikago": ("laikago_description/urdf/laikago.urdf", True),
    "panda": ("panda_description/urdf/panda.urdf", False),
    "panda_collision": ("panda_description/urdf/panda_collision.urdf", False),
    "pr2": ("pr2_description/urdf/pr2.urdf", True),
    "quadruped": ("quadruped_description/urdf/quadruped.urdf", True),
    "romeo": ("romeo_description/urdf/romeo.urdf", True),
    "romeo_laas_small": ("romeo_description/urdf/romeo_laas_small.urdf", True),
    "romeo_small": ("romeo_description/urdf/romeo_small.urdf", True),
    "simple_humanoid": ("simple_humanoid_description/urdf/simple_humanoid.urdf", True),
    "simple_humanoid_classical": ("simple_humanoid_description/urdf/simple_humanoid_classical.urdf", True),
    "so100": ("so_arm_description/urdf/so100.urdf", False),
    "so101": ("so_arm_description/urdf/so101.urdf", False),
    "solo8": ("solo_description/robots/solo.urdf", True),
    "solo12": ("solo_description/robots/solo12.urdf", True),
    "talos": ("talos_data/robots/talos_reduced.urdf", True),
    "talos_arm": ("talos_data/robots/talos_left_arm.urdf", False),
    "talos_box": ("talos_data/robots/talos_reduced_box.urdf", True),
    "talos_full": ("talos_data/robots/talos_full_v2.urdf", True),
    "talos_full_box": ("talos_data/robots/talos_full_v2_box.urdf", True),
    "talos_reduced_corrected": ("talos_data/robots/talos_reduced_corrected.urdf", True),
    "tiago": ("tiago_description/robots/tiago.urdf", False),
    "tiago_dual": ("tiago_description/robots/tiago_dual.urdf", False),
    "tiago_no_hand": ("tiago_description/robots/tiago_no_hand.urdf", False),
    "tiago_pro": ("tiago_pro_description/robots/tiago_pro.urdf", False),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", False),
    "ur3_gripper": ("ur_description/urdf/ur3_gripper.urdf", False),
    "ur3_limited": ("ur_description/urdf/ur3_joint_limited_robot.urdf", False),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", False),
    "ur5_gripper": ("ur_description/urdf/ur5_gripper.urdf", False),
    "ur5_limited": ("ur_description/urdf/ur5_joint_limited_robot.urdf", False),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", False),
    "ur10_limited": ("ur_description/urdf/ur10_joint_limited_robot.urdf", False),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", False),
    "z1": ("z1_description/urdf/z1.urdf", False),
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
        return (
            bool(self.types)
            and set(self.types) <= FLAT_URDF_JOINTS
            and rotations >= ARM_MIN_ROTATIONS
            and all(b <= ARM_MAX_BRANCH_JOINTS for b in self.branches)
        )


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
