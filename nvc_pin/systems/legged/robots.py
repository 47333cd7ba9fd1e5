"""Floating-base quadrupeds of example-robot-data: which frames are the feet, how they stand.

A :class:`LeggedRobot` is a :class:`~nvc_pin.model.robot.Robot` with a free-flyer base plus what a
legged controller needs and a URDF does not say:

* the point feet, by frame name (:data:`QUADRUPED_FEET`, the only robot-specific table);
* the standing configuration: the SRDF's ``"standing"`` reference configuration when the robot's
  description has one (Pinocchio's ``loadReferenceConfigurations``), else a crouch found by
  bending every knee, with the base lowered until the feet touch the ground;
* torque limits that are real: the URDF's effort limits where they are plausible, else the
  actuators' (:data:`ACTUATOR_LIMITS`: Solo12's URDF says 1000 N m, its motors give about 2.7 N m).
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...exceptions import FrameNotFound, InvalidParameter, RobotNotFound
from ...model.catalogue import EXAMPLE_ROBOTS, example_robot_urdf
from ...model.robot import Robot

#: foot frames of every 12-joint quadruped of example-robot-data, front-left first, in the order
#: (front left, front right, hind left, hind right)
QUADRUPED_FEET: dict[str, tuple[str, str, str, str]] = {
    "solo12": ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"),
    "go1": ("FL_foot", "FR_foot", "RL_foot", "RR_foot"),
    "go2": ("FL_foot", "FR_foot", "RL_foot", "RR_foot"),
    "a1": ("FL_foot", "FR_foot", "RL_foot", "RR_foot"),
    "b1": ("FL_foot", "FR_foot", "RL_foot", "RR_foot"),
    "laikago": ("FL_foot", "FR_foot", "RL_foot", "RR_foot"),
    "anymal": ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"),
    "anymal_c": ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"),
    "hyq": ("lf_foot", "rf_foot", "lh_foot", "rh_foot"),
}

#: peak joint torque [N m] of robots whose URDF effort limit is not the actuator's
#: (Solo12: 0.025 N m/A x 12 A x gear 9, about 2.7 N m, from the open-dynamic-robot-initiative's
#: actuator module)
ACTUATOR_LIMITS: dict[str, float] = {"solo12": 2.7}

#: an effort limit above this [N m] is a placeholder, not an actuator (Solo12's 1000)
PLAUSIBLE_EFFORT = 500.0


@dataclass(eq=False)
class LeggedRobot:
    """A floating-base robot with point feet.

    Attributes:
        robot: the :class:`~nvc_pin.model.robot.Robot` (free-flyer base, one input per joint),
            with the torque limits below as its control box.
        feet: the foot frames' names; foot_ids: their frame indices.
        x_stand: the standing state (nq+nv,): the base at the height where the lowest foot is at
            ``foot_height``, zero velocity.
        foot_height: the height of the foot frames' origins above the ground when standing [m]
            (a foot sphere's radius; 0 for a point).
        torque_limit: the per-joint torque bound (nu,) [N m] and where it came from
            (``torque_source``: ``"urdf"`` or ``"actuator"``).
        stand_source: ``"srdf"`` or ``"crouch"``.
    """

    robot: Robot
    feet: tuple[str, ...]
    foot_ids: tuple[int, ...]
    x_stand: np.ndarray
    foot_height: float
    torque_limit: np.ndarray
    torque_source: str
    stand_source: str

    @property
    def name(self) -> str:
        return self.robot.name

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(i.mass for i in self.robot.model.inertias))

    @property
    def weight(self) -> float:
        """``m g`` [N]."""
        return self.mass * float(np.linalg.norm(self.robot.model.gravity.linear))

    def foot_positions(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """World positions of the feet (nfeet, 3) [m] at configuration ``q``."""
        model = self.robot.model
        data = data or model.createData()
        pin.framesForwardKinematics(model, data, q)
        return np.array([data.oMf[i].translation for i in self.foot_ids])

    def with_foot_height(self, foot_height: float) -> LeggedRobot:
        """The same robot standing with its foot frames ``foot_height`` [m] above the ground (a
        plant's foot-sphere radius)."""
        if not (np.isfinite(foot_height) and foot_height >= 0):
            raise InvalidParameter("foot_height", foot_height, "a height >= 0 [m]")
        x = self.x_stand.copy()
        x[2] += foot_height - self.foot_height
        return LeggedRobot(self.robot, self.feet, self.foot_ids, x, float(foot_height), self.torque_limit,
                           self.torque_source, self.stand_source)

    def describe(self) -> dict:
        return {"robot": self.name, "feet": list(self.feet), "mass": self.mass, "torque_limit":
                self.torque_limit.tolist(), "torque_source": self.torque_source, "stand": self.stand_source,
                "base_height": float(self.x_stand[2])}


def quadrupeds() -> list[str]:
    """Names of the quadrupeds :func:`load_legged` knows, those installed first in the table's order."""
    return [n for n in QUADRUPED_FEET if n in EXAMPLE_ROBOTS]


def load_legged(name: str, foot_height: float = 0.0, visuals: bool = False) -> LeggedRobot:
    """The quadruped ``name`` of example-robot-data as a :class:`LeggedRobot`.

    Args:
        name: one of :func:`quadrupeds`.
        foot_height: the foot frames' height above the ground when standing [m] (the radius of
            the plant's foot spheres), >= 0.
        visuals: load the meshes (for a viewer; seconds for the larger robots).

    Raises:
        RobotNotFound: an unknown name (the message lists the quadrupeds).
        FrameNotFound: a foot frame missing from the URDF.
    """
    if name not in QUADRUPED_FEET:
        raise RobotNotFound(name, quadrupeds())
    if not (np.isfinite(foot_height) and foot_height >= 0):
        raise InvalidParameter("foot_height", foot_height, "a height >= 0 [m]")
    base = Robot.from_example_robot_data(name, floating_base=True, load_visuals=visuals)
    model = base.model
    feet = QUADRUPED_FEET[name]
    for f in feet:
        if not model.existFrame(f):
            raise FrameNotFound(f, [fr.name for fr in model.frames])
    ids = tuple(int(model.getFrameId(f)) for f in feet)
    limit, source = _torque_limit(name, base)
    robot = Robot(model, base.actuation, -limit, limit, base.visual_model, base.collision_model, name,
                  base.input_names, base.urdf_path)
    q, stand_source = _standing_configuration(name, model, ids)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    q[2] += foot_height - min(data.oMf[i].translation[2] for i in ids)
    x = np.concatenate([q, np.zeros(model.nv)])
    return LeggedRobot(robot, feet, ids, x, float(foot_height), limit, source, stand_source)


def _torque_limit(name: str, robot: Robot) -> tuple[np.ndarray, str]:
    if name in ACTUATOR_LIMITS:
        return np.full(robot.nu, ACTUATOR_LIMITS[name]), "actuator"
    effort = np.asarray(robot.u_max, dtype=float)
    if not np.all(np.isfinite(effort)) or np.any(effort <= 0) or np.any(effort > PLAUSIBLE_EFFORT):
        raise InvalidParameter(f"{name} effort limits", effort.tolist(),
                               f"URDF effort limits in (0, {PLAUSIBLE_EFFORT}] N m, or an entry in ACTUATOR_LIMITS")
    return effort.copy(), "urdf"


def _srdf_path(urdf_path: str) -> str | None:
    folder = os.path.dirname(os.path.dirname(urdf_path))
    found = sorted(glob.glob(os.path.join(folder, "srdf", "*.srdf")))
    stem = os.path.splitext(os.path.basename(urdf_path))[0]
    for path in found:
        if os.path.splitext(os.path.basename(path))[0] in (stem, stem.split("_")[0]):
            return path
    return found[0] if len(found) == 1 else None


def _standing_configuration(name: str, model: pin.Model, foot_ids) -> tuple[np.ndarray, str]:
    urdf, _, _ = example_robot_urdf(name)
    srdf = _srdf_path(urdf)
    if srdf is not None:
        try:
            pin.loadReferenceConfigurations(model, srdf, False)
        except Exception:  # a malformed SRDF: the crouch below
            pass
        if "standing" in model.referenceConfigurations:
            q = np.array(model.referenceConfigurations["standing"], dtype=float)
            q[3:7] = (0.0, 0.0, 0.0, 1.0)
            return q, "srdf"
    return _crouch(model, foot_ids), "crouch"


def _crouch(model: pin.Model, foot_ids) -> np.ndarray:
    """Neutral hips, thighs and knees bent so the feet sit below the hips: each leg's second and
    third joints at +-0.8 / -+1.6 rad, the sign that puts the foot closest under its hip."""
    q = pin.neutral(model)
    data = model.createData()
    for leg in range(4):
        best = None
        for s in (1.0, -1.0):
            trial = q.copy()
            j0 = 7 + 3 * leg
            trial[j0 + 1], trial[j0 + 2] = 0.8 * s, -1.6 * s
            pin.framesForwardKinematics(model, data, trial)
            hip = data.oMi[model.frames[foot_ids[leg]].parentJoint - 2].translation
            foot = data.oMf[foot_ids[leg]].translation
            score = np.linalg.norm((foot - hip)[:2]) - (hip - foot)[2]
            if best is None or score < best[0]:
                best = (score, trial[j0 + 1 : j0 + 3].copy())
        q[7 + 3 * leg + 1 : 7 + 3 * leg + 3] = best[1]
    return q
