"""A floating-base legged robot (a quadruped of example-robot-data) on MuJoCo's contacts with a floor.

:class:`MujocoLeggedPlant` is a :class:`~nvc_pin.sim.plants.mujoco.MujocoPlant` (the robot's own URDF,
the same rigid bodies as Pinocchio's model, the same state map and model check) with what a robot
that stands and walks needs, and MuJoCo cannot take from the URDF (its meshes do not load):

* **foot spheres**: one sphere per foot frame, centred on the frame, in the MuJoCo body of the
  frame's parent joint (the URDF's sphere radius of the foot link, else :data:`DEFAULT_FOOT_RADIUS`);
  sliding friction ``friction``, ``condim = 3``, an elliptic friction cone with ``impratio``
  :data:`IMPRATIO` (a standing foot does not creep), MuJoCo's default softness;
* **a floor**, the plane ``z = 0``, and **a base box** on the root link (the URDF's largest collision
  box of a link welded to it, else the box through the hip joints), so that a fall shows as a contact
  of the base (:meth:`MujocoLeggedPlant.base_on_ground`); only feet and base touch the floor,
  nothing touches anything else;
* **contacts on**: MuJoCo's constraint solver runs (:class:`MujocoPlant` switches it off), for the
  contacts only: joint limits and friction loss stay off (Pinocchio's model has neither).

Two edits keep MuJoCo's model the robot's and loadable:

* static links are fused into their parents (``fusestatic``), so the root body is the whole rigid
  base the free joint moves (Pinocchio's joint-1 inertia): ``base_mass`` scales it and a push acts
  at its centre of mass. Foot links fused into the shanks are no bodies of their own, which is why
  the spheres go into the body of the foot frame's joint;
* a link inertia MuJoCo refuses (principal moments violating ``A + B >= C``: the 1e-6 kg dummy
  root link of go1, b1, anymal and hyq, hyq's feet, anymal_c's cameras; a plain
  :class:`MujocoPlant` cannot load these robots) gets ``delta`` times the identity, taken back
  from a link welded to it (:func:`balance_welded_inertias`): every rigid group weighs what it did.

The plant also steps a feedback law at MuJoCo's rate (:meth:`MujocoPlant.step_with
<nvc_pin.sim.plants.mujoco.MujocoPlant.step_with>`, from MuJoCo's own state by default: the controller's
gains applied at 1 kHz between its updates), pushes the base
(:meth:`~MujocoLeggedPlant.set_base_force`) and reports the feet and their contact forces.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...exceptions import FrameNotFound, InvalidParameter, URDFError
from ...model.robot import Robot
from ...validation import as_array, positive_float
from .base import mass_scales
from .model import link_names
from .mujoco import MIN_INERTIA, MujocoPlant, moved_link
from .mujoco_state import FREE_FLYER

#: foot sphere radius [m] when the URDF has no sphere on the foot link
DEFAULT_FOOT_RADIUS = 0.02
#: MuJoCo's frictional-to-normal impedance ratio of the contacts (``opt.impratio``)
IMPRATIO = 100.0
#: collision bits: feet and base collide with the floor only
_FLOOR_BIT, _FOOT_BIT, _BASE_BIT = 1, 2, 4


class Collision(NamedTuple):
    """A URDF ``<collision>`` primitive: ``kind`` (``"box"``, ``"sphere"``, ...), ``size`` (the box's
    edges or the sphere's radius [m]), ``xyz`` [m] and ``rpy`` [rad] of its origin in the link."""

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


def urdf_collisions(path: str) -> dict[str, list[Collision]]:
    """``{link: [Collision]}`` of the URDF's primitive collision shapes (meshes left out)."""
    out: dict[str, list[Collision]] = {}
    for link in ET.parse(path).getroot().findall("link"):
        for col in link.findall("collision"):
            geom, origin = col.find("geometry"), col.find("origin")
            shape = geom[0] if geom is not None and len(geom) else None
            if shape is None or shape.tag not in ("box", "sphere"):
                continue
            size = shape.get("size") if shape.tag == "box" else shape.get("radius")
            xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
            rpy = origin.get("rpy", "0 0 0") if origin is not None else "0 0 0"
            out.setdefault(link.get("name"), []).append(
                Collision(shape.tag, tuple(map(float, size.split())), tuple(map(float, xyz.split())),
                          tuple(map(float, rpy.split()))))
    return out


def _moments(body) -> np.ndarray:
    """Principal moments (3,), ascending, of a spec body's inertia [kg m^2]."""
    full = np.asarray(body.fullinertia, dtype=float)
    if np.isfinite(full[0]):
        ixx, iyy, izz, ixy, ixz, iyz = full
        return np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    return np.sort(np.asarray(body.inertia, dtype=float))


def _shift(body, delta: float) -> None:
    """Add ``delta`` times the identity [kg m^2] to a spec body's inertia about its centre of mass."""
    full = np.asarray(body.fullinertia, dtype=float)
    if np.isfinite(full[0]):
        body.fullinertia = full + delta * np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    else:
        body.inertia = np.asarray(body.inertia, dtype=float) + delta


def balance_welded_inertias(spec, source: str) -> dict[str, float]:
    """Make every body's inertia one MuJoCo compiles (principal moments ``A <= B <= C`` with
    ``A >= 0`` and ``A + B >= C``) without changing what any rigid group weighs.

    A body that fails gets ``delta`` times the identity added (the least that passes, plus
    :data:`~nvc_pin.sim.plants.mujoco.MIN_INERTIA`); a body welded to it (no joint between) with room
    to spare gives the same ``delta`` back. Masses and centres of mass stay, so the group's inertia
    about its centre of mass is unchanged.

    Returns:
        ``{body: delta [kg m^2]}`` of the bodies that failed.

    Raises:
        URDFError: a body that fails and has no welded body to take ``delta`` from.
    """
    world = spec.worldbody.name

    def top(body):
        while not body.joints and body.parent.name != world:
            body = body.parent
        return body.name

    bodies = [b for b in spec.bodies if b.name != world]
    groups = {b.name: top(b) for b in bodies}
    changed = {}
    for body in bodies:
        lam = _moments(body)
        delta = max(lam[2] - lam[0] - lam[1], -lam[0], 0.0)
        if delta == 0.0:
            continue
        delta += MIN_INERTIA
        room = {}  # how much each welded body can give: its margin on both conditions
        for other in bodies:
            if other is not body and groups[other.name] == groups[body.name]:
                mo = _moments(other)
                room[other.name] = min(mo[0], mo[0] + mo[1] - mo[2])
        donor = max(room, key=room.get, default=None)
        if donor is None or room[donor] < delta + MIN_INERTIA:
            raise URDFError(source, f"link {body.name!r} has principal inertias {lam.tolist()} kg m^2 "
                                    "(MuJoCo needs A + B >= C) and no link welded to it can make up the difference")
        _shift(body, delta)
        _shift(spec.body(donor), -delta)
        changed[body.name] = float(delta)
    return changed


def contact_force(mj, m, d, geom: int) -> tuple[np.ndarray, float]:
    """``(world force (3,) [N] on geom ``geom`` from its contacts, deepest penetration [m])`` now."""
    force, depth, c6 = np.zeros(3), 0.0, np.zeros(6)
    for j in range(d.ncon):
        con = d.contact[j]
        if geom not in (con.geom1, con.geom2):
            continue
        mj.mj_contactForce(m, d, j, c6)
        f = con.frame.reshape(3, 3).T @ c6[:3]  # on geom2, by geom1
        force += f if con.geom2 == geom else -f
        depth = max(depth, -float(con.dist))
    return force, depth


class MujocoLeggedPlant(MujocoPlant):
    """MuJoCo's simulation of a floating-base legged robot's URDF with sphere feet on a floor.

    Args:
        urdf_path: the URDF the robot was built from.
        robot: the robot (a free-flyer base; never modified).
        feet: the foot frames (Pinocchio frame names), non-empty and distinct.
        ts: control period [s]; a whole multiple of ``timestep``.
        timestep: MuJoCo's step [s].
        foot_radius: foot sphere radius [m] > 0; ``None``: the largest sphere of the feet's links
            in the URDF, else :data:`DEFAULT_FOOT_RADIUS`.
        friction: sliding friction coefficient of feet, base and floor, > 0.
        base_mass: factor > 0 on the mass and inertia of the root body (every link welded to the
            free-flyer: :attr:`root_links`), on top of ``scale_mass``.
        scale_mass, damping, integrator: as :class:`~nvc_pin.sim.plants.mujoco.MujocoPlant`
            (``integrator`` defaults to ``"implicitfast"``).

    Attributes:
        root_body: the MuJoCo body the free joint moves (the root link's name).
        root_links: the URDF links fused into it.
        foot_radius: the spheres' radius [m].

    Raises:
        InvalidParameter: a robot without a free-flyer base, or a radius, friction or factor out of
            range, or empty or repeated ``feet``.
        FrameNotFound: an unknown foot frame (the message lists the valid ones).
        URDFError, ModelMismatch, MissingDependency, LinkNotFound: as :class:`MujocoPlant`.
    """

    name = "mujoco-legged"

    def __init__(self, urdf_path: str | os.PathLike, robot: Robot, feet: Sequence[str], ts: float,
                 timestep: float = 0.001, *, foot_radius: float | None = None, friction: float = 0.8,
                 base_mass: float = 1.0, scale_mass: Mapping[str, float] | None = None,
                 damping: Mapping[str, float] | float | None = None, integrator: str = "implicitfast"):
        model = robot.model
        if model.njoints < 2 or model.joints[1].shortname() != FREE_FLYER:
            raise InvalidParameter("robot", robot.name, "a robot with a free-flyer base "
                                   "(Robot.from_example_robot_data of a legged robot)")
        self.feet = self._check_feet(model, feet)
        self.friction = positive_float(friction, "friction")
        self.base_mass = positive_float(base_mass, "base_mass")
        self.foot_radius = None if foot_radius is None else positive_float(foot_radius, "foot_radius")
        self.root_body = moved_link(model, 1)
        self.root_links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == 1]
        self.requested_scale_mass = mass_scales(scale_mass, link_names(model))
        scales = dict(self.requested_scale_mass)
        if self.base_mass != 1.0:
            for link in self.root_links:
                scales[link] = scales.get(link, 1.0) * self.base_mass
        self.balanced_inertia: dict[str, float] = {}
        self._base_force = np.zeros(3)
        super().__init__(urdf_path, robot, ts, timestep, integrator, scales, damping)
        mj, m = self._mj, self.model
        self._foot_geoms = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"foot_{f}") for f in self.feet]
        self._base_geom = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "base_box")
        self._root = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, self.root_body)

    @staticmethod
    def _check_feet(model: pin.Model, feet: Sequence[str]) -> list[str]:
        if isinstance(feet, str) or not isinstance(feet, Sequence) or not feet:
            raise InvalidParameter("feet", feet, "a non-empty sequence of frame names, e.g. ['FL_FOOT', 'FR_FOOT']")
        names = [str(f) for f in feet]
        if len(set(names)) != len(names):
            raise InvalidParameter("feet", names, "distinct frame names (a foot named twice)")
        for name in names:
            if not model.existFrame(name):
                raise FrameNotFound(name, [f.name for f in model.frames])
            if model.frames[model.getFrameId(name)].parentJoint == 0:
                raise InvalidParameter("feet", name, "frames on a moving link (this one is fixed to the world)")
        return names

    # ----------------------------------------------------------------- spec
    def edit_spec(self, spec) -> None:
        """Contacts on (limits and friction loss off), static links fused, inertias MuJoCo accepts,
        a floor, the feet spheres and the base box (see the module notes)."""
        mj, model = self._mj, self.robot.model
        opt = spec.option
        opt.disableflags &= ~int(mj.mjtDisableBit.mjDSBL_CONSTRAINT)
        opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_LIMIT) | int(mj.mjtDisableBit.mjDSBL_FRICTIONLOSS)
        # an elliptic cone with a high impedance ratio: with the default pyramidal cone and ratio 1 a
        # standing foot creeps under a steady tangential force far inside the cone (solo12 standing:
        # 3.5 mm in 3 s at a ratio |f_t| / f_n of 0.05; 0.1 mm with these), as published quadruped
        # MJCFs do (MuJoCo Menagerie's go1 raises impratio "to reduce slippage")
        opt.cone = mj.mjtCone.mjCONE_ELLIPTIC
        opt.impratio = IMPRATIO
        spec.compiler.fusestatic = True
        self.balanced_inertia = balance_welded_inertias(spec, self.urdf_path)
        shapes = urdf_collisions(self.urdf_path)
        if self.foot_radius is None:
            radii = [c.size[0] for f in self.feet for c in shapes.get(self._foot_link(f), []) if c.kind == "sphere"]
            self.foot_radius = max(radii, default=DEFAULT_FOOT_RADIUS)
        friction = [self.friction, 0.005, 0.0001]
        floor = spec.worldbody.add_geom()
        floor.name, floor.type, floor.size = "floor", mj.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, 1.0]
        floor.contype, floor.conaffinity, floor.friction = _FLOOR_BIT, _FOOT_BIT | _BASE_BIT, friction
        for name in self.feet:
            frame = model.frames[model.getFrameId(name)]
            geom = self._body(spec, moved_link(model, frame.parentJoint)).add_geom()
            geom.name, geom.type, geom.size = f"foot_{name}", mj.mjtGeom.mjGEOM_SPHERE, [self.foot_radius, 0, 0]
            geom.pos = np.array(frame.placement.translation)
            geom.contype, geom.conaffinity, geom.condim, geom.friction = _FOOT_BIT, _FLOOR_BIT, 3, friction
        link, half, pos, quat = self._base_box(shapes)
        box = self._body(spec, link).add_geom()
        box.name, box.type, box.size, box.pos, box.quat = "base_box", mj.mjtGeom.mjGEOM_BOX, half, pos, quat
        box.contype, box.conaffinity, box.condim, box.friction = _BASE_BIT, _FLOOR_BIT, 3, friction

    def _body(self, spec, link: str | None):
        body = spec.body(link) if link else None
        if body is None:
            raise URDFError(self.urdf_path, f"MuJoCo's model has no body {link!r} of the robot")
        return body

    def _foot_link(self, frame: str) -> str:
        """The URDF link of a foot frame: the frame itself if it is a link, else its nearest link above."""
        model = self.robot.model
        f = model.frames[model.getFrameId(frame)]
        while f.type != pin.FrameType.BODY and f.parentFrame != 0:
            f = model.frames[f.parentFrame]
        return f.name

    def _base_box(self, shapes: Mapping[str, list[Collision]]) -> tuple[str, list, np.ndarray, np.ndarray]:
        """``(link, half sizes [m], centre [m], quaternion (w, x, y, z))`` of the base's collision box:
        the largest URDF box of a root link, else the box spanning the hip joints in x and y (half
        height: half the smaller half width)."""
        boxes = [(np.prod(c.size), link, c) for link in self.root_links
                 for c in shapes.get(link, []) if c.kind == "box"]
        if boxes:
            _, link, c = max(boxes, key=lambda b: b[0])
            quat = pin.Quaternion(pin.rpy.rpyToMatrix(np.array(c.rpy)))
            return link, list(0.5 * np.array(c.size)), np.array(c.xyz), np.array([quat.w, quat.x, quat.y, quat.z])
        model = self.robot.model
        hips = np.array([model.jointPlacements[j].translation
                         for j in range(2, model.njoints) if model.parents[j] == 1])
        lo, hi = hips.min(axis=0), hips.max(axis=0)
        half = np.maximum(0.5 * (hi - lo), 0.01)
        half[2] = 0.5 * min(half[0], half[1])
        return self.root_body, list(half), 0.5 * (lo + hi), np.array([1.0, 0.0, 0.0, 0.0])

    # ----------------------------------------------------------------- plant
    def reset(self, x0: npt.ArrayLike) -> None:
        """Set MuJoCo's state to ``x0`` (nq+nv,); the base force set last stays applied."""
        super().reset(x0)
        self.data.xfrc_applied[self._root, :3] = self._base_force

    def set_base_force(self, f: npt.ArrayLike | None) -> None:
        """Apply the constant world-frame force ``f`` (3,) [N] at the root body's centre of mass
        (the whole rigid base's) from now on; ``None`` removes it."""
        self._base_force = np.zeros(3) if f is None else as_array(f, (3,), "base force f")
        self.data.xfrc_applied[self._root, :3] = self._base_force

    # ---------------------------------------------------------------- contacts
    def _now(self) -> None:
        """MuJoCo's positions and contact forces at the current state, under the torque applied last."""
        self._mj.mj_forward(self.model, self.data)

    def foot_positions(self) -> np.ndarray:
        """World positions (nfeet, 3) [m] of the foot frames (the spheres' centres) now."""
        self._mj.mj_kinematics(self.model, self.data)
        return self.data.geom_xpos[self._foot_geoms].copy()

    def foot_forces(self) -> np.ndarray:
        """World force (nfeet, 3) [N] of the floor on each foot now (normal force up, positive z),
        summed over its contacts."""
        self._now()
        return np.array([contact_force(self._mj, self.model, self.data, g)[0] for g in self._foot_geoms])

    def penetration(self) -> float:
        """The deepest overlap [m] of a foot sphere or the base box with the floor now (0: none)."""
        self._now()
        return max(contact_force(self._mj, self.model, self.data, g)[1] for g in [*self._foot_geoms, self._base_geom])

    def base_on_ground(self) -> bool:
        """The base box touches the floor now (a fall)."""
        self._now()
        d = self.data
        return any(self._base_geom in (d.contact[j].geom1, d.contact[j].geom2) for j in range(d.ncon))

    def describe(self) -> dict:
        """:meth:`MujocoPlant.describe` with ``feet``, ``foot_radius`` [m], ``friction``, ``base_mass``,
        ``root_body``, ``root_links``, ``balanced_inertia`` (``{link: delta [kg m^2]}``) and
        ``scale_mass`` as requested (the base factor apart)."""
        return {**super().describe(), "scale_mass": dict(self.requested_scale_mass), "feet": list(self.feet),
                "foot_radius": self.foot_radius, "friction": self.friction, "base_mass": self.base_mass,
                "root_body": self.root_body, "root_links": list(self.root_links),
                "balanced_inertia": dict(self.balanced_inertia)}
