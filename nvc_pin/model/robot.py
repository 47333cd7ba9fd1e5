"""A Pinocchio model with its actuation and control limits.

The state of a robot is ``x = (q, v)`` with ``q`` of size ``nq`` (a configuration on
the model's Lie group) and ``v`` of size ``nv``; tangent vectors of the state have
size ``2 nv``. The generalized force is ``tau = B u`` with the actuation matrix
``B`` of shape ``(nv, nu)``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import InvalidLimits, JointNotFound, URDFError
from ..validation import as_array, as_limit_vector, as_vector
from .urdf_checks import check_urdf_text

#: Joint types whose configuration space is a vector space or SO(2). Their
#: ``pin.integrate`` / ``pin.difference`` Jacobians are the identity, which the fast
#: paths use (tests check it against ``pin.dIntegrate``).
FLAT_JOINT_TYPES = frozenset(
    {
        "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
        "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
        "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
        "JointModelRevoluteUnboundedUnaligned", "JointModelTranslation",
        "JointModelHX", "JointModelHY", "JointModelHZ", "JointModelHelicalUnaligned",
    }
)


@dataclass(eq=False)
class Robot:
    """Pinocchio model + actuation ``B`` (nv x nu) + control box ``[u_min, u_max]``.

    Build it with :meth:`from_urdf`, :meth:`from_urdf_string` or
    :meth:`from_example_robot_data` rather than directly.

    Attributes:
        model: the Pinocchio model (never modified by nvc_pin).
        actuation: ``B``, shape ``(nv, nu)``: ``tau = B u`` [N or N m per unit of u].
        u_min, u_max: control limits, shape ``(nu,)``; ``inf`` where unbounded.
        visual_model: Pinocchio geometry for display, or ``None``.
        name: a label for summaries and file names.
        input_names: one name per control input.
    """

    model: pin.Model
    actuation: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    visual_model: pin.GeometryModel | None = None
    collision_model: pin.GeometryModel | None = None
    name: str = "robot"
    input_names: tuple[str, ...] = ()
    urdf_path: str | None = None
    is_flat: bool = field(init=False)

    def __post_init__(self) -> None:
        nv = self.model.nv
        self.actuation = as_array(self.actuation, (nv, self.actuation.shape[1]), "actuation")
        nu = self.actuation.shape[1]
        self.u_min = as_limit_vector(self.u_min, nu, "u_min")
        self.u_max = as_limit_vector(self.u_max, nu, "u_max")
        if np.any(self.u_min > self.u_max):
            raise InvalidLimits(
                f"u_min must not exceed u_max; got u_min={self.u_min.tolist()}, u_max={self.u_max.tolist()}"
            )
        if not self.input_names:
            self.input_names = tuple(f"u{i}" for i in range(nu))
        self.is_flat = all(j.shortname() in FLAT_JOINT_TYPES for j in list(self.model.joints)[1:])

    # ------------------------------------------------------------------ sizes
    @property
    def nq(self) -> int:
        """Configuration size."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Velocity (tangent) size."""
        return self.model.nv

    @property
    def nu(self) -> int:
        """Number of control inputs."""
        return self.actuation.shape[1]

    @property
    def nx(self) -> int:
        """Size of the state ``x = (q, v)``: ``nq + nv``."""
        return self.model.nq + self.model.nv

    @property
    def ndx(self) -> int:
        """Size of a state tangent vector: ``2 nv``."""
        return 2 * self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, the universe excluded."""
        return list(self.model.names)[1:]

    # ------------------------------------------------------------------ states
    def joint_id(self, name: str) -> int:
        """Pinocchio joint index of ``name``; :class:`JointNotFound` lists the valid names."""
        if not self.model.existJointName(name):
            raise JointNotFound(name, self.joint_names)
        return int(self.model.getJointId(name))

    def neutral_state(self) -> np.ndarray:
        """``x = (q_neutral, 0)``."""
        return np.concatenate([pin.neutral(self.model), np.zeros(self.nv)])

    def state(
        self,
        positions: dict[str, float | Sequence[float]] | None = None,
        velocities: dict[str, float | Sequence[float]] | None = None,
    ) -> np.ndarray:
        """A state from joint positions and velocities given by joint name.

        Joints not named stay at the neutral configuration and at rest. A position of
        a joint with one degree of freedom is its angle [rad] or offset [m], also for a
        continuous joint (stored as ``(cos, sin)``); other joints take their ``q`` block.
        """
        q = pin.neutral(self.model)
        v = np.zeros(self.nv)
        for name, value in (positions or {}).items():
            j = self.model.joints[self.joint_id(name)]
            arr = np.atleast_1d(np.asarray(value, dtype=object))
            if j.nv == 1 and j.nq == 2 and arr.size == 1:
                (angle,) = as_vector(arr, 1, f"position of joint {name!r}")
                q[j.idx_q : j.idx_q + 2] = np.cos(angle), np.sin(angle)
            else:
                q[j.idx_q : j.idx_q + j.nq] = as_vector(arr, j.nq, f"position of joint {name!r}")
        for name, value in (velocities or {}).items():
            j = self.model.joints[self.joint_id(name)]
            v[j.idx_v : j.idx_v + j.nv] = as_vector(value, j.nv, f"velocity of joint {name!r}")
        return np.concatenate([q, v])

    def validate_state(self, x: npt.ArrayLike, what: str = "x0") -> np.ndarray:
        """A finite state of size ``nq + nv`` with a normalized configuration."""
        x = as_vector(x, self.nx, what)
        q = x[: self.nq]
        if not pin.isNormalized(self.model, q, 1e-6):
            from ..exceptions import InvalidParameter

            raise InvalidParameter(
                what, x.tolist(), "a configuration on the model's manifold (unit quaternions, cos^2 + sin^2 = 1)"
            )
        pin.normalize(self.model, q)
        x[: self.nq] = q
        return x

    # ------------------------------------------------------------- factories
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        actuated_joints: Sequence[str] | None = None,
        *,
        actuation: npt.ArrayLike | None = None,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        floating_base: bool = False,
        package_dirs: Sequence[str] | None = None,
        load_visuals: bool = True,
        name: str | None = None,
    ) -> Robot:
        """Load a URDF file.

        Args:
            path: the URDF file.
            actuated_joints: names of the driven joints, each at most once (each of their
                degrees of freedom gets an input). Default: every joint but a floating base.
            actuation: an explicit ``B`` of shape ``(nv, nu)`` instead of ``actuated_joints``.
            u_min, u_max: control limits; default ``-/+`` the URDF effort limits of the
                actuated joints (an effort of 0, meaning "not stated", gives no limit).
            floating_base: prepend a free-flyer joint (quaternion base).
            package_dirs: folders where ``package://`` mesh paths resolve.
            load_visuals: also load the visual geometry (for Meshcat).
            name: label, default the URDF's robot name.

        Raises:
            URDFError: a missing, unreadable or malformed file.
            JointNotFound: an actuated joint the model lacks (the message lists the valid ones).
            InvalidParameter: an actuated joint named twice, or both ``actuated_joints`` and ``actuation``.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise URDFError(path, "no such file")
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise URDFError(path, str(exc)) from None
        dirs = list(package_dirs or []) + [os.path.dirname(os.path.abspath(path))]
        return cls._build(text, path, actuated_joints, actuation, u_min, u_max, floating_base, dirs, load_visuals, name)

    @classmethod
    def from_urdf_string(
        cls,
        text: str,
        actuated_joints: Sequence[str] | None = None,
        *,
        actuation: npt.ArrayLike | None = None,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        floating_base: bool = False,
        load_visuals: bool = False,
        name: str | None = None,
    ) -> Robot:
        """Like :meth:`from_urdf`, from URDF text (meshes are not resolved)."""
        return cls._build(text, "<string>", actuated_joints, actuation, u_min, u_max, floating_base, [], load_visuals, name)

    @classmethod
    def from_example_robot_data(cls, name: str, actuated_joints: Sequence[str] | None = None, **kwargs) -> Robot:
        """Load a robot shipped by the ``example-robot-data`` package (see :mod:`nvc_pin.model.catalogue`)."""
        from .catalogue import example_robot_urdf

        path, package_dir, floating = example_robot_urdf(name)
        kwargs.setdefault("floating_base", floating)
        kwargs.setdefault("name", name)
        return cls.from_urdf(path, actuated_joints, package_dirs=[package_dir], **kwargs)

    @classmethod
    def _build(cls, text, source, actuated_joints, actuation, u_min, u_max, floating_base, dirs, load_visuals, name):
        check_urdf_text(text, source)
        try:
            model = (
                pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if floating_base else pin.buildModelFromXML(text)
            )
        except Exception as exc:  # Pinocchio raises a bare RuntimeError/ValueError
            raise URDFError(source, str(exc).strip() or type(exc).__name__) from None
        if model.nv == 0:
            raise URDFError(source, "the model has no moving joint")
        visual = collision = None
        if load_visuals:
            visual = _load_geometry(text, model, pin.GeometryType.VISUAL, dirs)
        B, inputs, efforts = _actuation(model, actuated_joints, actuation, floating_base)
        lo = -efforts if u_min is None else u_min
        hi = efforts if u_max is None else u_max
        robot_name = name or ET.fromstring(text).get("name") or "robot"
        return cls(
            model=model, actuation=B, u_min=lo, u_max=hi, visual_model=visual, collision_model=collision,
            name=robot_name, input_names=inputs, urdf_path=None if source == "<string>" else source,
        )


def _load_geometry(text, model, kind, dirs):
    try:
        return pin.buildGeomFromUrdfString(model, text, kind, package_dirs=dirs)
    except Exception:
        return None


def _actuation(model, actuated_joints, actuation, floating_base):
    """B (nv x nu), input names and the URDF effort limits of the inputs."""
    nv = model.nv
    if actuation is not None:
        if actuated_joints is not None:
            from ..exceptions import InvalidParameter

            raise InvalidParameter("actuation", "both actuated_joints and actuation", "one of the two")
        B = np.asarray(actuation, dtype=float)
        if B.ndim != 2 or B.shape[0] != nv:
            from ..exceptions import ShapeError

            raise ShapeError("actuation", B.shape, f"({nv}, nu)")
        # |u_i| <= min_j effort_j / |B_ji| over the joints the input drives (stated efforts only)
        effort = np.asarray(model.effortLimit, dtype=float)
        efforts = np.full(B.shape[1], np.inf)
        for i in range(B.shape[1]):
            touched = (np.abs(B[:, i]) > 0) & (effort > 0)
            if touched.any():
                efforts[i] = float(np.min(effort[touched] / np.abs(B[touched, i])))
        return B, tuple(f"u{i}" for i in range(B.shape[1])), efforts
    names = list(model.names)[1:]
    if actuated_joints is None:
        actuated_joints = names[1:] if floating_base else names
    if isinstance(actuated_joints, str):
        actuated_joints = [actuated_joints]
    actuated_joints = list(actuated_joints)
    seen: set[str] = set()
    for jname in actuated_joints:
        if jname in seen:
            from ..exceptions import InvalidParameter

            raise InvalidParameter("actuated_joints", actuated_joints, f"each joint at most once ({jname!r} is given "
                                                                       f"{actuated_joints.count(jname)} times)")
        seen.add(jname)
    cols, inputs = [], []
    for jname in actuated_joints:
        if not model.existJointName(jname):
            raise JointNotFound(jname, names)
        j = model.joints[model.getJointId(jname)]
        for k in range(j.nv):
            cols.append(j.idx_v + k)
            inputs.append(jname if j.nv == 1 else f"{jname}[{k}]")
    if not cols:
        raise JointNotFound("<none>", names)
    B = np.zeros((nv, len(cols)))
    B[cols, range(len(cols))] = 1.0
    eff = np.asarray(model.effortLimit, dtype=float)[cols]
    efforts = np.where(eff > 0, eff, np.inf)
    return B, tuple(inputs), efforts
