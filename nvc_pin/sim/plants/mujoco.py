"""A plant simulated by MuJoCo from the robot's own URDF.

``mujoco.MjSpec.from_file`` reads the URDF and the spec is edited before ``compile()`` so that
MuJoCo integrates the rigid-body model Pinocchio holds:

* every link stays a body named after it (``fusestatic`` off), masses come from the URDF's
  ``<inertial>`` only (``inertiafromgeom`` off); geoms and meshes are dropped (dynamics need
  none, and ``package://`` meshes would not load); constraints are off (no contacts, joint
  limits or friction loss: Pinocchio's ABA has none);
* a moving body without mass or inertia (e.g. ``biped3link.urdf``'s ``hip_x_link``) gets
  :data:`MIN_MASS` / :data:`MIN_INERTIA` (MuJoCo refuses zero); :meth:`MujocoPlant.describe`
  lists those bodies;
* a robot with a free-flyer gets a free joint of the same name on its root body; gravity is
  the Pinocchio model's.

The control enters as ``data.qfrc_applied = B u`` (in MuJoCo's dof order), held over ``ts``
(:meth:`MujocoPlant.step`) or, from a torque law, over each of its samples
(:meth:`MujocoPlant.step_with`).
Joints are matched by name; :mod:`.mujoco_state` maps the states. MuJoCo's model must be the
robot's (:mod:`.mujoco_match`: joint types, axes, anchors, and the mass, centre of mass and inertia
each joint moves, after the plant's own ``scale_mass``): a URDF of another robot is refused.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...exceptions import InvalidParameter, MissingDependency, URDFError
from ...model.robot import Robot
from ...validation import positive_float
from .base import damping_per_dof, mass_scales, parameter_record
from .mujoco_match import check_same_robot
from .mujoco_state import FREE_FLYER, StateMap
from .torque import TorqueLaw, checked_torque, held_state, steps_per_sample, torque_samples

#: Mass [kg] and principal inertia [kg m^2] given to bodies that have less (MuJoCo's compiler bounds).
MIN_MASS = 1e-9
MIN_INERTIA = 1e-9

#: Accepted ``integrator`` names (case-insensitive) -> ``mujoco.mjtIntegrator`` members.
INTEGRATORS = {"euler": "mjINT_EULER", "rk4": "mjINT_RK4", "implicit": "mjINT_IMPLICIT",
               "implicitfast": "mjINT_IMPLICITFAST"}


def mujoco_timing(ts: float, timestep: float, integrator: str) -> tuple[float, float, int, str]:
    """``(ts, timestep, steps per period, integrator)`` checked: ``ts`` [s] a whole multiple of
    MuJoCo's ``timestep`` [s], ``integrator`` one of :data:`INTEGRATORS` (any case).

    Raises:
        InvalidParameter: a step that is not a positive number, a period that is not a whole
            multiple of the step, or an unknown integrator.
    """
    ts, timestep = positive_float(ts, "ts"), positive_float(timestep, "timestep")
    nstep = int(round(ts / timestep))
    if nstep < 1 or abs(nstep * timestep - ts) > 1e-9 * ts:
        raise InvalidParameter("ts", ts, f"a whole multiple of timestep = {timestep:g} s")
    key = str(integrator).lower()
    if key not in INTEGRATORS:
        raise InvalidParameter("integrator", integrator, f"one of {sorted(INTEGRATORS)} (any case)")
    return ts, timestep, nstep, key


def rigid_body_spec(mj, spec, timestep: float, integrator: str, gravity) -> None:
    """Make ``spec`` the rigid bodies of the URDF as Pinocchio holds them: inertias as written
    (none from geometry, no static fusing), every geom and mesh removed; MuJoCo's step
    ``timestep`` [s], ``integrator`` (a key of :data:`INTEGRATORS`) and ``gravity`` (3,)
    [m/s^2]; no automatic reset of a diverging run (it must stay visible)."""
    c = spec.compiler
    c.fusestatic = False
    c.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    c.boundmass, c.boundinertia = MIN_MASS, MIN_INERTIA
    for geom in list(spec.geoms):
        spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    opt = spec.option
    opt.timestep = timestep
    opt.integrator = getattr(mj.mjtIntegrator, INTEGRATORS[integrator])
    opt.gravity = np.asarray(gravity, dtype=float)
    if hasattr(mj.mjtDisableBit, "mjDSBL_AUTORESET"):
        opt.disableflags |= int(mj.mjtDisableBit.mjDSBL_AUTORESET)


def scale_spec_masses(spec, scale_mass: Mapping[str, float]) -> None:
    """Each body's mass and rotational inertia multiplied by its factor in ``scale_mass``."""
    for body_name, factor in scale_mass.items():
        body = spec.body(body_name)
        body.mass *= factor
        body.inertia = np.asarray(body.inertia) * factor
        body.fullinertia = np.asarray(body.fullinertia) * factor


def moved_link(model: pin.Model, jid: int) -> str | None:
    """The URDF link (Pinocchio body frame, MuJoCo body) whose frame is joint ``jid``'s frame, or ``None``."""
    return next((f.name for f in model.frames
                 if f.type == pin.FrameType.BODY and f.parentJoint == jid
                 and model.frames[f.parentFrame].type == pin.FrameType.JOINT), None)


def import_mujoco():
    """The ``mujoco`` module, or :class:`~nvc_pin.exceptions.MissingDependency` with the pip extra
    when it is missing or older than 3.3.4."""
    try:
        import mujoco
    except ImportError:
        raise MissingDependency("mujoco", "mujoco", "MujocoPlant") from None
    # the model editing below needs MjSpec.from_file and MjSpec.delete, both new in MuJoCo 3.3.4
    spec = getattr(mujoco, "MjSpec", None)
    if not (hasattr(spec, "from_file") and hasattr(spec, "delete")):
        raise MissingDependency("mujoco", "mujoco", "MujocoPlant", installed=getattr(mujoco, "__version__", "?"),
                                required=">=3.3.4")
    return mujoco


class MujocoPlant:
    """MuJoCo's simulation of the robot's URDF, stepped ``round(ts / timestep)`` times per period.

    Args:
        urdf_path: the URDF the robot was built from.
        robot: the robot (never modified); its joint names must be MuJoCo's.
        ts: control period [s]; a whole multiple of ``timestep``.
        timestep: MuJoCo's integration step [s].
        integrator: ``"RK4"``, ``"Euler"`` (semi-implicit, implicit in damping), ``"implicit"``
            or ``"implicitfast"``.
        scale_mass: ``{body: factor > 0}``: scale a body's (URDF link's) mass and inertia.
        damping: ``{joint: d}`` or a scalar for every joint but a free-flyer: MuJoCo's
            ``dof_damping``, a viscous force ``-d v`` [N s/m or N m s/rad].

    Attributes:
        model, data: MuJoCo's ``MjModel`` and its one reused ``MjData``.
        state_map: the :class:`~nvc_pin.sim.plants.mujoco_state.StateMap` between the two states.
        nstep: MuJoCo steps per control period.

    Raises:
        MissingDependency: ``mujoco`` is not installed.
        URDFError: MuJoCo cannot load the file, or its joints are not the robot's.
        ModelMismatch: the file is another robot (a joint's type, axis or anchor, or the mass,
            centre of mass or inertia it moves, differs; :mod:`.mujoco_match`). A ``URDFError``.
        InvalidParameter: a step, integrator, factor or coefficient out of range, or a
            control acting on a free-flyer's translation.
        LinkNotFound, JointNotFound: an unknown name (the message lists the valid ones).
    """

    name = "mujoco"

    def __init__(self, urdf_path: str | os.PathLike, robot: Robot, ts: float, timestep: float = 0.001,
                 integrator: str = "RK4", scale_mass: Mapping[str, float] | None = None,
                 damping: Mapping[str, float] | float | None = None):
        mujoco = import_mujoco()
        self._mj = mujoco
        self.robot = robot
        self.urdf_path = os.fspath(urdf_path)
        self.ts, self.timestep, self.nstep, self.integrator = mujoco_timing(ts, timestep, integrator)
        if not os.path.isfile(self.urdf_path):
            raise URDFError(self.urdf_path, "no such file")
        try:
            spec = mujoco.MjSpec.from_file(self.urdf_path)
        except Exception as exc:  # MuJoCo raises a bare ValueError with its parser's reason
            raise URDFError(self.urdf_path, f"MuJoCo cannot load it: {str(exc).strip()}") from None
        self.scale_mass = mass_scales(scale_mass, [b.name for b in spec.bodies])
        self.damping = damping_per_dof(robot, damping)
        self._edit(spec)
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise URDFError(self.urdf_path, f"MuJoCo cannot compile it: {str(exc).strip()}") from None
        self.state_map = StateMap(mujoco, self.model, robot, self.urdf_path)
        check_same_robot(mujoco, self.model, self.state_map, robot, self.urdf_path, self.scale_mass,
                         (MIN_MASS, MIN_INERTIA))
        m, v_pin, v_mj = self.model, self.state_map.v_pin, self.state_map.v_mj
        m.dof_damping[v_mj] = self.damping[v_pin]
        m.dof_armature[v_mj] = robot.model.armature[v_pin]
        if hasattr(m, "dof_dampingpoly"):
            m.dof_dampingpoly[:] = 0.0
        self._B = np.zeros((m.nv, robot.nu))
        self._B[v_mj] = robot.actuation[v_pin]
        for _, _, vp, _ in self.state_map.free:
            if np.any(robot.actuation[vp : vp + 3]):
                raise InvalidParameter("robot.actuation", robot.actuation.tolist(),
                                       "no input on a free-flyer's translation (its force frame turns with the body)")
        self.data = mujoco.MjData(m)
        self._x = np.full(robot.nx, np.nan)

    # ----------------------------------------------------------------- spec
    def _edit(self, spec) -> None:
        """Make ``spec`` the rigid-body model Pinocchio holds (see the module's notes), with the options."""
        mj = self._mj
        rigid_body_spec(mj, spec, self.timestep, self.integrator, self.robot.model.gravity.linear)
        if hasattr(spec.compiler, "alignfree"):
            spec.compiler.alignfree = False
        spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONSTRAINT)
        scale_spec_masses(spec, self.scale_mass)
        model = self.robot.model
        for jid, joint in enumerate(list(model.joints)[1:], start=1):
            if joint.shortname() != FREE_FLYER:
                continue
            child = moved_link(model, jid)
            body = spec.body(child) if child else None
            if body is None or body.parent.name != spec.worldbody.name:
                raise URDFError(self.urdf_path, f"the free-flyer {model.names[jid]!r} moves link {child!r}, "
                                                "which is not a root body in MuJoCo's model")
            body.add_freejoint().name = model.names[jid]
        self.edit_spec(spec)

    def edit_spec(self, spec) -> None:
        """A subclass's own changes to ``spec`` before ``compile()``, made after the rigid-body edit
        above (no geoms, constraints off, masses scaled, free joints added); none here."""

    # -------------------------------------------------------------- mapping
    def to_mujoco(self, x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of Pinocchio's state ``x`` (nq+nv,)."""
        return self.state_map.to_mujoco(x)

    def from_mujoco(self, qpos: npt.ArrayLike, qvel: npt.ArrayLike) -> np.ndarray:
        """Pinocchio's state ``x`` (nq+nv,) of MuJoCo's ``qpos``, ``qvel`` (quaternions normalized)."""
        return self.state_map.from_mujoco(qpos, qvel)

    # ----------------------------------------------------------------- plant
    def reset(self, x0: npt.ArrayLike) -> None:
        """Set MuJoCo's state to ``x0`` (nq+nv,), validated (a :meth:`step` from ``x0`` then starts there)."""
        x = self.robot.validate_state(x0, "x0")
        self._mj.mj_resetData(self.model, self.data)
        self._write(x)

    def _write(self, x: np.ndarray) -> None:
        self.data.qpos[:], self.data.qvel[:] = self.to_mujoco(x)
        self._x = np.array(x, dtype=float)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state (nq+nv,) one control period after ``x`` under the constant control ``u`` (nu,).

        When ``x`` is the state this plant returned last (or was reset to), MuJoCo continues from
        its own state (a continuous joint keeps its turns); any other ``x`` is written in first.
        """
        x = np.asarray(x, dtype=float)
        if x.shape != self._x.shape or not (x == self._x).all():
            self._write(x)
        d = self.data
        np.dot(self._B, u, out=d.qfrc_applied)
        self._mj.mj_step(self.model, d, self.nstep)
        self._x = self.from_mujoco(d.qpos, d.qvel)
        return self._x.copy()

    @property
    def steps_per_period(self) -> int:
        """MuJoCo steps per control period: :attr:`nstep`."""
        return self.nstep

    def torque_samples(self, rate: float) -> int:
        """Torque samples per period of ``rate`` [Hz] (:func:`~nvc_pin.sim.plants.torque.torque_samples`).

        Raises:
            InvalidParameter: a rate whose period is not a whole number of MuJoCo steps (the valid ones listed).
        """
        return torque_samples(rate, self.ts, self.nstep, f"MuJoCo plant ({self.name})")

    def step_with(self, law: TorqueLaw, x: np.ndarray | None = None, samples: int | None = None) -> np.ndarray:
        """The state (nq+nv,) one control period after ``x`` with the torque ``u = law(i, x_i)`` (nu,)
        [N or N m] held over MuJoCo steps ``i p .. (i + 1) p - 1`` (``p = nstep / samples``), ``x_i``
        the state at the first of them: a feedback law at ``samples / ts`` Hz between the
        controller's updates (:mod:`~nvc_pin.sim.plants.torque`).

        Args:
            law: ``law(i, x) -> u`` for ``i = 0 .. samples - 1``.
            x: the state to start from, as in :meth:`step` (MuJoCo continues from its own state when
                ``x`` is the one it returned last); default: MuJoCo's current state.
            samples: torque samples per period, a divisor of :attr:`nstep`; default :attr:`nstep`
                (every MuJoCo step).

        Raises:
            InvalidParameter: no state yet (call :meth:`reset` first), or ``samples`` not dividing
                :attr:`nstep`.
            ShapeError, NonFiniteError: a torque of another size, or with NaN or infinity.
        """
        start = held_state(x, self._x, f"MuJoCo plant ({self.name})")
        if x is not None and (start.shape != self._x.shape or not (start == self._x).all()):
            self._write(start)
        samples, per = steps_per_sample(samples, self.nstep, f"MuJoCo plant ({self.name})")
        mj, m, d, nu = self._mj, self.model, self.data, self.robot.nu
        x = self._x.copy()
        for i in range(samples):
            np.dot(self._B, checked_torque(law, i, x, nu), out=d.qfrc_applied)
            mj.mj_step(m, d, per)
            x = self.from_mujoco(d.qpos, d.qvel)
        self._x = x
        return x.copy()

    def describe(self) -> dict:
        """``{"plant", "robot", "urdf", "mujoco", "integrator", "timestep", "nstep", "ts", "scale_mass",
        "damping", "mass_bounded"}``; ``mass_bounded`` names the bodies raised to the minimum mass or inertia."""
        m, mj = self.model, self._mj
        low = (m.body_mass <= MIN_MASS) | (m.body_inertia.min(axis=1) <= MIN_INERTIA)
        low[0] = False  # the world
        return {
            "plant": self.name, "robot": self.robot.name, "urdf": self.urdf_path, "mujoco": mj.__version__,
            "integrator": self.integrator, "timestep": self.timestep, "nstep": self.nstep, "ts": self.ts,
            **parameter_record(self.scale_mass, self.damping, self.robot),
            "mass_bounded": [mj.mj_id2name(m, mj.mjtObj.mjOBJ_BODY, int(i)) for i in np.flatnonzero(low)],
        }
