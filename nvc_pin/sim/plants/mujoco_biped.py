"""The three-link biped on MuJoCo's soft contacts, seen through the hybrid model's labelling.

The controller keeps its hybrid model (:mod:`nvc_pin.dynamics.hybrid`: a pinned stance toe, plastic
impacts, leg 1 always the stance leg). This plant is a different simulator of the same robot:
``mujoco.MjSpec.from_file`` reads the biped's URDF (the planar joints as in the URDF: the hip
on two slides, legs and torso on hinges about ``y``) and the spec is edited before
``compile()``:

* every link stays a body (``fusestatic`` off, so ``toe1``/``toe2`` exist), masses from the
  URDF's ``<inertial>`` only; the massless ``hip_x_link`` gets MuJoCo's minimum
  (:data:`~nvc_pin.sim.plants.mujoco.MIN_MASS`); visual geometry is dropped;
* a sphere of radius ``r`` (:class:`FootContact`) at each toe and a ground plane at
  ``z = -r``, so a toe *point* on ``z = 0`` is a sphere touching the plane, as in the hybrid
  model; only feet and ground collide; friction and the contact's softness are MuJoCo's
  (``solref``, ``solimp``), pyramidal cone, ``condim = 3``.

What the plant adds to MuJoCo, and why:

* **Stance from contacts.** The plant tracks which physical leg is the stance leg. A
  touchdown is the first MuJoCo step at which the swing foot's sphere has a contact with the
  ground; the legs then swap roles. The state handed back is relabelled (physical leg
  ``i`` -> controller leg 1 when ``i`` is the stance leg, :class:`~nvc_pin.dynamics.hybrid.Relabelling`),
  and the controls come back the same way (``u_s`` to the stance motor).
* **Foot clearance.** A kneeless leg's foot passes below the ground at mid-stance; the hybrid
  model's guard ignores that (it counts a touchdown only when the swing foot comes down
  through ``z = 0`` while ahead of the stance foot by ``min_lead``). The plant does the same
  with MuJoCo's collision filter: the swing foot collides only once it is ahead by
  ``min_lead`` *and* above the ground (then until touchdown or until it falls behind
  again; with ``backward``, also once behind by ``min_lead`` while moving backward, the model's
  backward step); the new swing foot stops colliding at touchdown (no double support, as in the
  model). Without this the swing foot would strike the ground at every mid-stance.
* **Stance velocity projected** (``project_stance_velocity``, default on). MuJoCo's toe is
  never exactly still (soft contact, slip, an impact spread over a few milliseconds); the
  controller's model holds it fixed. The state handed back has its velocity replaced by the
  plastic-impact velocity at the stance toe (``pin.impulseDynamics``: the velocity with a
  still stance toe closest in kinetic energy). MuJoCo itself continues from its own state;
  :attr:`MujocoBipedPlant.projection` records the size of the correction.

How MuJoCo's contact differs from the hybrid model (measured per run, :meth:`contact_record`):
soft (the sphere sinks a few millimetres: ``max_penetration_m``), slipping (the stance toe
moves while it carries the robot: ``stance_slip_m``), no plastic impact (the foot's velocity
drops over several steps after first contact, and both feet may carry load in that time).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from ...exceptions import InvalidParameter, URDFError
from ...model.robot import Robot
from ...validation import positive_float
from .base import mass_scales
from .mujoco import MIN_INERTIA, MIN_MASS, import_mujoco, mujoco_timing, rigid_body_spec, scale_spec_masses
from .mujoco_match import check_same_robot
from .mujoco_state import StateMap
from .torque import checked_torque, held_state, steps_per_sample, torque_samples

#: bit of the feet's ``contype`` and of the ground's ``conaffinity`` (feet collide with the ground only)
_FOOT_BIT, _GROUND_BIT = 2, 1


@dataclass(frozen=True)
class FootContact:
    """The feet and the ground in MuJoCo.

    Attributes:
        radius: foot sphere radius [m] (the ground plane sits at ``z = -radius``).
        friction: sliding friction coefficient of foot and ground (MuJoCo combines the two by max).
        solref: ``(time constant [s], damping ratio)`` of the contact (MuJoCo's default is
            ``(0.02, 1)``; the default here is stiffer, see the module notes). The time
            constant must be at least twice the timestep.
        solimp: MuJoCo's impedance ``(d0, dwidth, width [m], midpoint, power)``.
        min_lead: how far ahead of the stance foot the swing foot must be to collide [m]
            (the hybrid guard's ``min_lead``).
    """

    radius: float = 0.01
    friction: float = 1.0
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    min_lead: float = 0.05

    def __post_init__(self) -> None:
        positive_float(self.radius, "radius")
        positive_float(self.friction, "friction")
        positive_float(self.min_lead, "min_lead", allow_zero=True)
        if len(self.solref) != 2 or not all(np.isfinite(self.solref)) or self.solref[0] <= 0 or self.solref[1] <= 0:
            raise InvalidParameter("solref", self.solref, "(time constant > 0 [s], damping ratio > 0)")
        if len(self.solimp) != 5 or not all(np.isfinite(self.solimp)):
            raise InvalidParameter("solimp", self.solimp, "five finite numbers (d0, dwidth, width, midpoint, power)")


class MujocoBipedPlant:
    """MuJoCo's simulation of ``biped3link.urdf`` with point-like feet on a ground plane.

    Args:
        urdf_path: the biped's URDF.
        robot: the controller's robot (never modified): joints ``hip_x, hip_z, leg1, leg2,
            torso``, actuation ``B`` (5, 2) of :func:`nvc_pin.systems.biped.model.make_robot`.
        ts: control period [s]; a whole multiple of ``timestep``.
        timestep: MuJoCo's step [s].
        integrator: ``"implicitfast"`` (default), ``"implicit"``, ``"euler"`` or ``"rk4"``.
        contact: feet and ground (:class:`FootContact`).
        scale_mass: ``{body: factor > 0}``: a link's mass and rotational inertia multiplied
            (e.g. ``{"torso": 1.1}``).
        project_stance_velocity: hand back the velocity projected on a still stance toe (see
            the module notes).
        stance_frames: the toe frames (bodies) of the controller's leg 1 and leg 2.
        legs: the two leg joints, in the same order.

    Attributes:
        model, data: MuJoCo's ``MjModel`` and ``MjData``.
        stance_leg: the physical leg (0: ``leg1``, 1: ``leg2``) that is the stance leg now.
        events: ``(0, s)`` per touchdown in the last :meth:`step`, ``s`` [s] into the period.
        contact_force: world force (3,) [N] of the ground on the stance foot at the end of the
            last period.
        projection: the largest velocity change of the projection in each period [m/s, rad/s].

    Raises:
        MissingDependency: ``mujoco`` is not installed.
        URDFError: MuJoCo cannot load the file, or its joints or toe bodies are not the robot's.
        ModelMismatch: the file is another robot (:mod:`.mujoco_match`; a ``URDFError``).
        InvalidParameter: a step, integrator or factor out of range.
        LinkNotFound: an unknown body in ``scale_mass`` (the message lists the valid ones).
    """

    name = "mujoco-biped"

    def __init__(self, urdf_path: str | os.PathLike, robot: Robot, ts: float, timestep: float = 0.0005,
                 integrator: str = "implicitfast", contact: FootContact | None = None,
                 scale_mass: Mapping[str, float] | None = None, project_stance_velocity: bool = True,
                 stance_frames: tuple[str, str] = ("toe1", "toe2"), legs: tuple[str, str] = ("leg1", "leg2"),
                 backward: bool = False):
        mujoco = import_mujoco()
        self._mj = mujoco
        self.robot = robot
        self.urdf_path = os.fspath(urdf_path)
        self.ts, self.timestep, self.nstep, self.integrator = mujoco_timing(ts, timestep, integrator)
        self.contact = contact or FootContact()
        if self.contact.solref[0] < 2.0 * self.timestep:
            raise InvalidParameter("contact.solref", self.contact.solref,
                                   f"a time constant >= 2 timestep = {2 * self.timestep:g} s")
        self.project_stance_velocity = bool(project_stance_velocity)
        #: backward steps: the swing foot also collides once behind the stance foot by ``min_lead``
        #: and moving backward (the hybrid guard's ``backward``)
        self.backward = bool(backward)
        if not os.path.isfile(self.urdf_path):
            raise URDFError(self.urdf_path, "no such file")
        try:
            spec = mujoco.MjSpec.from_file(self.urdf_path)
        except Exception as exc:  # MuJoCo raises a bare ValueError with its parser's reason
            raise URDFError(self.urdf_path, f"MuJoCo cannot load it: {str(exc).strip()}") from None
        bodies = [b.name for b in spec.bodies]
        for name in stance_frames:
            if name not in bodies:
                raise URDFError(self.urdf_path, f"no toe body {name!r}; bodies: {', '.join(bodies)}")
        self.scale_mass = mass_scales(scale_mass, bodies)
        self._edit(spec, stance_frames)
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise URDFError(self.urdf_path, f"MuJoCo cannot compile it: {str(exc).strip()}") from None
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.state_map = StateMap(mujoco, m, robot, self.urdf_path)
        check_same_robot(mujoco, m, self.state_map, robot, self.urdf_path, self.scale_mass, (MIN_MASS, MIN_INERTIA))
        obj = mujoco.mjtObj
        self._feet = [mujoco.mj_name2id(m, obj.mjOBJ_GEOM, f"{n}_foot") for n in stance_frames]
        self._toes = [mujoco.mj_name2id(m, obj.mjOBJ_BODY, n) for n in stance_frames]
        self._ground = mujoco.mj_name2id(m, obj.mjOBJ_GEOM, "ground")
        from ...dynamics.hybrid import PlasticImpact, Relabelling

        self._relabel = Relabelling(robot.model, [legs])
        self._impact = PlasticImpact(robot.model, stance_frames[0])
        self._x = np.full(robot.nx, np.nan)
        self.stance_leg = 0
        self.events: list[tuple[int, float]] = []
        self.record_contact_force = True
        self.contact_force = np.zeros(3)
        self.projection: list[float] = []
        self._clear_record()

    # ----------------------------------------------------------------- spec
    def _edit(self, spec, toes) -> None:
        """Bodies and masses as in the URDF, foot spheres, a ground plane, the options."""
        mj = self._mj
        rigid_body_spec(mj, spec, self.timestep, self.integrator, self.robot.model.gravity.linear)
        fc = self.contact
        friction = [fc.friction, 0.005, 0.0001]
        ground = spec.worldbody.add_geom()
        ground.name, ground.type = "ground", mj.mjtGeom.mjGEOM_PLANE
        ground.size, ground.pos = [0.0, 0.0, 1.0], [0.0, 0.0, -fc.radius]
        ground.contype, ground.conaffinity, ground.friction = _GROUND_BIT, _FOOT_BIT, friction
        for name in toes:
            foot = spec.body(name).add_geom()
            foot.name, foot.type, foot.size = f"{name}_foot", mj.mjtGeom.mjGEOM_SPHERE, [fc.radius, 0.0, 0.0]
            foot.contype, foot.conaffinity, foot.condim, foot.friction = _FOOT_BIT, _GROUND_BIT, 3, friction
            foot.solref, foot.solimp = list(fc.solref), list(fc.solimp)
        scale_spec_masses(spec, self.scale_mass)

    # -------------------------------------------------------------- mapping
    def _physical(self, x: np.ndarray) -> np.ndarray:
        """The state in the URDF's leg order of the controller's state ``x`` (the map is its own inverse)."""
        return self._relabel(x) if self.stance_leg == 1 else x

    def to_mujoco(self, x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of the controller's state ``x`` (leg 1 = the current stance leg)."""
        return self.state_map.to_mujoco(self._physical(np.asarray(x, dtype=float)))

    def from_mujoco(self, qpos: npt.ArrayLike, qvel: npt.ArrayLike) -> np.ndarray:
        """The controller's state (leg 1 = the current stance leg) of MuJoCo's ``qpos``, ``qvel``, not projected."""
        return self._physical(self.state_map.from_mujoco(qpos, qvel))

    def toe(self, leg: int) -> np.ndarray:
        """World position (3,) [m] of physical leg ``leg``'s toe point (0: ``leg1``, 1: ``leg2``)."""
        return self.data.xpos[self._toes[leg]].copy()

    # -------------------------------------------------------------- contact
    def _collide(self, leg: int, on: bool) -> None:
        g = self._feet[leg]
        self.model.geom_contype[g] = _FOOT_BIT if on else 0
        self.model.geom_conaffinity[g] = _GROUND_BIT if on else 0

    def _colliding(self, leg: int) -> bool:
        return bool(self.model.geom_contype[self._feet[leg]])

    def _filter(self) -> None:
        """Foot clearance: the stance foot collides; the swing foot once ahead by ``min_lead`` and
        above the ground (then until it falls behind again)."""
        st, sw = self.stance_leg, 1 - self.stance_leg
        self._collide(st, True)
        xpos = self.data.xpos
        lead = xpos[self._toes[sw], 0] - xpos[self._toes[st], 0]
        armed = lead > self.contact.min_lead or (self.backward and lead < -self.contact.min_lead
                                                 and self._toe_velocity(sw)[0] < 0.0)
        self._collide(sw, armed and (self._colliding(sw) or xpos[self._toes[sw], 2] > 0.0))

    def _toe_velocity(self, leg: int) -> np.ndarray:
        """World linear velocity (3,) [m/s] of the toe of physical leg ``leg``."""
        out = np.zeros(6)
        self._mj.mj_objectVelocity(self.model, self.data, self._mj.mjtObj.mjOBJ_BODY, self._toes[leg], out, 0)
        return out[3:]

    def _foot_force(self, leg: int) -> tuple[int, np.ndarray]:
        """``(contacts, world force (3,) [N] of the ground on the foot)`` in the current ``data``."""
        mj, d = self._mj, self.data
        g = self._feet[leg]
        force, n, c6 = np.zeros(3), 0, np.zeros(6)
        for j in range(d.ncon):
            con = d.contact[j]
            if g not in (con.geom1, con.geom2):
                continue
            mj.mj_contactForce(self.model, d, j, c6)
            f = con.frame.reshape(3, 3).T @ c6[:3]  # on geom2, by geom1
            force += f if con.geom2 == g else -f
            self._max_pen = max(self._max_pen, -float(con.dist))
            n += 1
        return n, force

    # ----------------------------------------------------------------- plant
    def _clear_record(self) -> None:
        self._max_pen = 0.0
        self._slips: list[float] = []
        self._touchdowns: list[tuple[float, int]] = []
        self._t = 0.0
        self._stance_start = np.zeros(3)
        self._slide = 0.0

    def reset(self, x0: npt.ArrayLike) -> None:
        """Start from the controller's state ``x0`` with physical ``leg1`` as the stance leg."""
        x = self.robot.validate_state(x0, "x0")
        self._mj.mj_resetData(self.model, self.data)
        self.stance_leg = 0
        self._clear_record()
        self.projection = []
        # a fresh start has no swing history: the swing foot collides only once it is above the ground
        # (as the model's guard, which needs a crossing from above), not because a previous run, or
        # the spec, left it colliding
        self._collide(1, False)
        self._write(x)
        self._stance_start = self.toe(0)

    def _write(self, x: np.ndarray) -> None:
        self.data.qpos[:], self.data.qvel[:] = self.to_mujoco(x)
        self._mj.mj_forward(self.model, self.data)
        self._filter()
        self._x = np.array(x, dtype=float)

    def _observe(self) -> np.ndarray:
        x = self.from_mujoco(self.data.qpos, self.data.qvel)
        if self.project_stance_velocity and np.all(np.isfinite(x)):
            nq = self.robot.nq
            v = self._impact.velocity(x[:nq], x[nq:])
            self.projection.append(float(np.abs(v - x[nq:]).max()))
            x[nq:] = v
        return x

    def _apply(self, u: np.ndarray) -> None:
        """``qfrc_applied`` of the controller's ``u``: ``B u`` in the controller's labelling, moved
        to the physical legs and to MuJoCo's dof order."""
        tau = self.robot.actuation @ u
        if self.stance_leg == 1:
            tau = tau[self._relabel.perm_dx[: self.robot.nv]]
        self.data.qfrc_applied[self.state_map.v_mj] = tau[self.state_map.v_pin]

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The controller's state one period after ``x`` under the constant ``u`` = (u_s, u_m) [N m].

        When ``x`` is the state this plant returned last, MuJoCo continues from its own state;
        any other ``x`` is written in (with the current stance leg as leg 1).
        """
        u = np.asarray(u, dtype=float)
        return self._advance(np.asarray(x, dtype=float), lambda i, x: u, 1, checked=False)

    @property
    def steps_per_period(self) -> int:
        """MuJoCo steps per control period: :attr:`nstep`."""
        return self.nstep

    def torque_samples(self, rate: float) -> int:
        """Torque samples per period of ``rate`` [Hz] (:func:`~nvc_pin.sim.plants.torque.torque_samples`)."""
        return torque_samples(rate, self.ts, self.nstep, "MuJoCo biped plant")

    def step_with(self, law, x: np.ndarray | None = None, samples: int | None = None) -> np.ndarray:
        """As :meth:`step` with the torque ``u = law(i, x_i)`` held over MuJoCo steps
        ``i p .. (i + 1) p - 1`` (``p = nstep / samples``), ``x_i`` the controller's state then (in
        the labels of the stance leg at that instant: a touchdown inside a sample relabels the legs
        from the next one on). ``samples`` defaults to every MuJoCo step.

        Raises:
            InvalidParameter: no state yet, or ``samples`` not dividing :attr:`nstep`.
            ShapeError, NonFiniteError: a torque of another size, or with NaN or infinity.
        """
        start = held_state(x, self._x, "MuJoCo biped plant")
        samples, _ = steps_per_sample(samples, self.nstep, "MuJoCo biped plant")
        return self._advance(start, law, samples, checked=True)

    def _advance(self, x: np.ndarray, law, samples: int, checked: bool) -> np.ndarray:
        """One period from ``x`` with ``law`` at ``samples`` samples (see :meth:`step_with`)."""
        self.events = []
        if x.shape != self._x.shape or not (x == self._x).all():
            self._write(x)
        mj, m, d = self._mj, self.model, self.data
        nu, per = self.robot.nu, self.nstep // samples
        h = m.opt.timestep
        u = checked_torque(law, 0, x, nu) if checked else law(0, x)
        self._apply(u)
        for i in range(self.nstep):
            if i and i % per == 0:
                u = checked_torque(law, i // per, self._observe(), nu)
                self._apply(u)
            mj.mj_step(m, d)
            sw = 1 - self.stance_leg
            if self._colliding(sw) and self._foot_force(sw)[0]:  # touchdown of the swing foot
                st_toe = self.toe(self.stance_leg)
                self._slips.append(float(np.linalg.norm(st_toe[[0, 2]] - self._stance_start[[0, 2]])))
                self.stance_leg = sw
                # the new swing foot leaves the ground's collision at once (no double support, as in the
                # model); it collides again only once above the ground (_filter), so a foot still on the
                # ground cannot count as a backward step at the next substep (the legs would chatter)
                self._collide(1 - sw, False)
                self._stance_start = self.toe(sw)
                self.events.append((0, (i + 1) * h))
                self._touchdowns.append((self._t + (i + 1) * h, sw))
                self._apply(u)  # u_s drives the new stance leg, as after the model's reset
            self._filter()
        self._t += self.nstep * h
        if self.record_contact_force:
            self.contact_force = self._foot_force(self.stance_leg)[1]
        self._x = self._observe()
        return self._x.copy()

    def touchdowns(self) -> list[float]:
        """Times [s] into the last period at which the swing foot touched down."""
        return [s for _, s in self.events]

    def stance_force(self) -> np.ndarray:
        """:attr:`contact_force` (3,) [N], the stance foot's at the end of the last period."""
        return np.array(self.contact_force, dtype=float)

    # ---------------------------------------------------------------- record
    def contact_record(self) -> dict:
        """How MuJoCo's contact differed from the hybrid model's since :meth:`reset`:
        ``max_penetration_m`` (deepest foot-ground overlap), ``stance_slip_m`` (how far each
        stance toe moved between its touchdown and the next, statistics over the steps),
        ``projection`` (the velocity change of the stance projection [m/s, rad/s]: median, p99,
        max), ``touchdowns`` (count)."""
        slips = np.asarray(self._slips, float)
        proj = np.asarray(self.projection, float)

        def stats(a):
            if a.size == 0:
                return None
            return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}

        return {"max_penetration_m": self._max_pen, "stance_slip_m": stats(slips), "projection": stats(proj),
                "touchdowns": len(self._touchdowns)}

    def describe(self) -> dict:
        """The plant's record: kind, MuJoCo version, integrator, steps, contact parameters, mass changes."""
        return {
            "plant": self.name, "robot": self.robot.name, "urdf": self.urdf_path, "mujoco": self._mj.__version__,
            "integrator": self.integrator, "timestep": self.timestep, "nstep": self.nstep, "ts": self.ts,
            "contact": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.contact).items()},
            "scale_mass": dict(self.scale_mass), "project_stance_velocity": self.project_stance_velocity,
        }
