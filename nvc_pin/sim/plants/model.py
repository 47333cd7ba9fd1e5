"""A plant integrated from Pinocchio's model: ``substeps`` steps of a scheme per control period.

With the controller's own scheme and step (``scheme="euler"``, ``substeps=1``) the plant is the
controller's discrete model (no mismatch); RK4 on finer steps, changed masses or joint damping
make a plant that is not the model. Parameter changes go to a copy of the robot's model.

Mass scaling works on the spatial inertias that Pinocchio's URDF parser builds: a link on a
moving joint owns that joint's ``model.inertias[j]`` minus the links fused into it through fixed
joints, and each fused link's inertia is kept (in its own frame) on the frame of its fixed joint.
Scaling link ``L`` by ``s`` adds ``(s - 1) I_L`` (expressed in the joint frame) to its joint's
inertia; inertias are linear in their dynamic parameters ``(m, m c, I)``, so the sum is exact.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...dynamics.continuous import Dynamics
from ...dynamics.discretization import RK4, Discretization, make_discretization
from ...model.robot import Robot
from ...validation import check_count, positive_float
from .base import damping_per_dof, mass_scales, parameter_record
from .torque import TorqueLaw, checked_torque, held_state, steps_per_sample, torque_samples


def link_names(model: pin.Model) -> list[str]:
    """Names of the model's links (Pinocchio body frames), in frame order."""
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]


def _link_inertia(model: pin.Model, frame_id: int) -> np.ndarray:
    """Dynamic parameters (10,) of the link of body frame ``frame_id``, in its joint's frame."""
    frame = model.frames[frame_id]
    prev = model.frames[frame.parentFrame]
    if prev.type == pin.FrameType.FIXED_JOINT:  # a link fused into its parent joint's body
        return prev.placement.act(prev.inertia).toDynamicParameters()
    joint = frame.parentJoint
    own = model.inertias[joint].toDynamicParameters()
    for other in model.frames:
        if other.type == pin.FrameType.FIXED_JOINT and other.parentJoint == joint:
            own = own - other.placement.act(other.inertia).toDynamicParameters()
    return own


def scaled_model(model: pin.Model, scale_mass: Mapping[str, float]) -> pin.Model:
    """A copy of ``model`` whose links' masses and rotational inertias are multiplied.

    Args:
        model: a model built from a URDF by Pinocchio's parser (left unchanged).
        scale_mass: ``{link name: factor > 0}`` (validated, see :func:`~nvc_pin.sim.plants.base.mass_scales`).

    Returns:
        The changed copy; each link keeps its centre of mass.
    """
    out = model.copy()
    for link, factor in scale_mass.items():
        fid = out.getFrameId(link, pin.FrameType.BODY)
        frame = out.frames[fid]
        own = _link_inertia(out, fid)
        joint = frame.parentJoint
        total = out.inertias[joint].toDynamicParameters() + (factor - 1.0) * own
        out.inertias[joint] = pin.Inertia.FromDynamicParameters(total)
        prev = out.frames[frame.parentFrame]
        if prev.type == pin.FrameType.FIXED_JOINT:
            prev.inertia = pin.Inertia.FromDynamicParameters(factor * prev.inertia.toDynamicParameters())
            out.frames[frame.parentFrame] = prev
    return out


class ViscousDynamics(Dynamics):
    """``vdot = ABA(q, v, B u - d v)``: the robot's dynamics with viscous joint damping.

    Args:
        robot: the robot.
        damping: ``d`` (nv,) [N s/m or N m s/rad].
    """

    def __init__(self, robot: Robot, damping: np.ndarray):
        super().__init__(robot)
        self.damping = np.asarray(damping, dtype=float)

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``a = M(q)^-1 (B u - d v - h(q, v))`` [rad/s^2 or m/s^2]."""
        return pin.aba(self.model, self.data, q, v, self.B @ u - self.damping * v)

    def derivatives(self, q: np.ndarray, v: np.ndarray, u: np.ndarray):
        """``(a, da/dq, da/dv, da/du)``; ``da/dv`` holds the damping's ``-Minv diag(d)``."""
        d = self.data
        pin.computeABADerivatives(self.model, d, q, v, self.B @ u - self.damping * v)
        return d.ddq.copy(), d.ddq_dq.copy(), d.ddq_dv - d.Minv * self.damping, d.Minv @ self.B


class _ViscousRK4(RK4):
    """RK4 of :class:`ViscousDynamics`: the damping is evaluated at every stage."""

    def __init__(self, robot: Robot, dt: float, damping: np.ndarray):
        super().__init__(robot, dt)
        self.dynamics = ViscousDynamics(robot, damping)


class ModelPlant:
    """Pinocchio's model integrated with ``substeps`` steps of ``scheme`` per control period.

    Args:
        robot: the robot (never modified).
        ts: control period [s]; ``u`` is held constant over it.
        scheme: ``"rk4"`` (classical RK4 on the manifold) or ``"euler"`` (semi-implicit), as in
            :func:`~nvc_pin.dynamics.discretization.make_discretization`.
        substeps: integration steps per period (step ``ts / substeps``).
        scale_mass: ``{link: factor > 0}``: scale a URDF link's mass and rotational inertia
            (on a copy of the model), e.g. ``{"pole": 1.2}``.
        damping: ``{joint: d}`` or a scalar for every joint but a free-flyer: a viscous force
            ``-d v`` [N s/m or N m s/rad] added to ``B u``. Semi-implicit Euler evaluates it at
            the start of each step, RK4 at every stage.

    Attributes:
        robot: the robot given; plant_robot: the robot integrated (``robot`` itself, or a copy
            with the changed model); discretization: the one-step map of ``ts / substeps``.

    Raises:
        InvalidParameter: ``ts``, ``substeps``, ``scheme``, a factor or a coefficient out of range.
        LinkNotFound, JointNotFound: an unknown name (the message lists the valid ones).
    """

    name = "model"

    def __init__(self, robot: Robot, ts: float, scheme: str = "rk4", substeps: int = 5,
                 scale_mass: Mapping[str, float] | None = None, damping: Mapping[str, float] | float | None = None):
        self.robot = robot
        self.ts = positive_float(ts, "ts")
        self.substeps = check_count("substeps", substeps, 1)
        self.scheme = scheme
        self.scale_mass = mass_scales(scale_mass, link_names(robot.model))
        self.damping = damping_per_dof(robot, damping)
        dt = self.ts / self.substeps
        self.plant_robot = (
            dataclasses.replace(robot, model=scaled_model(robot.model, self.scale_mass)) if self.scale_mass else robot
        )
        self._nq = robot.nq
        self._x = np.full(robot.nx, np.nan)  # the state reset to or reached last (step_with without x)
        self._damped = bool(np.any(self.damping))
        self.discretization: Discretization
        if not self._damped:
            self.discretization = make_discretization(self.plant_robot, dt, scheme)
        elif scheme == "rk4":
            self.discretization = _ViscousRK4(self.plant_robot, dt, self.damping)
        else:
            # semi-implicit Euler evaluates every force at the start of the step: there -d v
            # is one more generalized force, an input of the actuation [B | I]
            nv, nu = robot.nv, robot.nu
            augmented = dataclasses.replace(
                self.plant_robot, actuation=np.hstack([robot.actuation, np.eye(nv)]),
                u_min=np.full(nu + nv, -np.inf), u_max=np.full(nu + nv, np.inf), input_names=(),
            )
            self.discretization = make_discretization(augmented, dt, scheme)

    @property
    def dt(self) -> float:
        """Integration step ``ts / substeps`` [s]."""
        return self.discretization.dt

    @property
    def steps_per_period(self) -> int:
        """Integration steps per control period: ``substeps``."""
        return self.substeps

    def torque_samples(self, rate: float) -> int:
        """Torque samples per period of ``rate`` [Hz] (:func:`~nvc_pin.sim.plants.torque.torque_samples`).

        Raises:
            InvalidParameter: a rate whose period is not a whole number of substeps (the valid ones listed).
        """
        return torque_samples(rate, self.ts, self.substeps, f"{self.scheme} plant")

    def _advance(self, x: np.ndarray, u: np.ndarray, n: int) -> np.ndarray:
        """``n`` integration steps from ``x`` under the constant ``u``."""
        step = self.discretization.step
        if self._damped and self.scheme == "euler":
            d, nq = self.damping, self._nq
            for _ in range(n):
                x = step(x, np.concatenate([u, -d * x[nq:]]))
            return x
        for _ in range(n):
            x = step(x, u)
        return x

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state (nq+nv,) one control period after ``x`` under the constant control ``u`` (nu,)."""
        self._x = self._advance(x, u, self.substeps)
        return self._x

    def step_with(self, law: TorqueLaw, x: np.ndarray | None = None, samples: int | None = None) -> np.ndarray:
        """The state (nq+nv,) one control period after ``x`` with the torque ``u = law(i, x_i)`` (nu,)
        held over substeps ``i p .. (i + 1) p - 1`` (``p = substeps / samples``), ``x_i`` the state
        at the first of them: a torque law at ``samples / ts`` Hz (:mod:`~nvc_pin.sim.plants.torque`).

        Args:
            law: ``law(i, x) -> u`` for ``i = 0 .. samples - 1``.
            x: the state (nq+nv,) to start from; default the last one reset to or reached.
            samples: torque samples per period, a divisor of ``substeps``; default ``substeps``.

        Raises:
            InvalidParameter: ``samples`` not dividing ``substeps``, or no state to start from.
            ShapeError, NonFiniteError: a torque of another size, or with NaN or infinity.
        """
        x = held_state(x, self._x, "model plant")
        samples, per = steps_per_sample(samples, self.substeps, f"{self.scheme} plant")
        nu = self.robot.nu
        for i in range(samples):
            x = self._advance(x, checked_torque(law, i, x, nu), per)
        self._x = x
        return x

    def reset(self, x0: npt.ArrayLike) -> None:
        """Check ``x0`` (nq+nv,) and hold it (the start of a :meth:`step_with` without a state); the
        dynamics keep no other state between steps."""
        self._x = np.array(self.robot.validate_state(x0, "x0"), dtype=float)

    def describe(self) -> dict:
        """``{"plant", "robot", "scheme", "substeps", "dt", "ts", "scale_mass", "damping"}``."""
        return {
            "plant": self.name, "robot": self.robot.name, "scheme": self.scheme, "substeps": self.substeps,
            "dt": self.dt, "ts": self.ts, **parameter_record(self.scale_mass, self.damping, self.robot),
        }
