"""Typed exceptions of nvc_pin.

Every error that a user can cause derives from :class:`NvcError`, so a caller can
catch one class. Each message says what was given and what would be valid.
"""

from __future__ import annotations

from collections.abc import Iterable


class NvcError(Exception):
    """Base class of every error raised by nvc_pin on purpose."""


class URDFError(NvcError):
    """The URDF is missing, unreadable or malformed."""

    def __init__(self, source: str, reason: str):
        self.source = source
        self.reason = reason
        super().__init__(f"cannot load URDF {source!r}: {reason}")


class RobotNotFound(NvcError):
    """An example-robot-data name that is not shipped."""

    def __init__(self, name: str, available: Iterable[str]):
        self.name = name
        self.available = sorted(available)
        super().__init__(
            f"unknown robot {name!r}; available: {', '.join(self.available)}"
        )


class JointNotFound(NvcError):
    """A joint name that the model does not have."""

    def __init__(self, name: str, joints: Iterable[str]):
        self.name = name
        self.joints = list(joints)
        super().__init__(
            f"joint {name!r} is not in the model; valid joints: {', '.join(self.joints)}"
        )


class FrameNotFound(NvcError):
    """A frame name that the model does not have."""

    def __init__(self, name: str, frames: Iterable[str]):
        self.name = name
        self.frames = list(frames)
        super().__init__(
            f"frame {name!r} is not in the model; valid frames: {', '.join(self.frames)}"
        )


class LinkNotFound(FrameNotFound):
    """A link (URDF ``<link>``, Pinocchio body frame, MuJoCo body) that the model does not have."""

    def __init__(self, name: str, links: Iterable[str]):
        self.name = name
        self.links = self.frames = list(links)
        NvcError.__init__(self, f"link {name!r} is not in the model; valid links: {', '.join(self.links)}")


class ShapeError(NvcError, ValueError):
    """An array of the wrong shape."""

    def __init__(self, what: str, shape: tuple, expected: str):
        self.what = what
        self.shape = tuple(shape)
        self.expected = expected
        super().__init__(f"{what} has shape {self.shape}; expected {expected}")


class NonFiniteError(NvcError, ValueError):
    """An input that holds NaN or infinity."""

    def __init__(self, what: str):
        self.what = what
        super().__init__(f"{what} holds NaN or infinite entries; all entries must be finite")


class InvalidLimits(NvcError, ValueError):
    """Control limits that are not an ordered, finite box."""


class InvalidWeights(NvcError, ValueError):
    """Cost weights or regularisation that are not symmetric positive (semi-)definite."""


class InvalidParameter(NvcError, ValueError):
    """A scalar parameter outside its valid range."""

    def __init__(self, name: str, value: object, valid: str):
        self.name = name
        self.value = value
        self.valid = valid
        super().__init__(f"{name} = {value!r} is invalid; expected {valid}")


class SolverError(NvcError):
    """A QP backend failed or is missing."""


class VisualizationError(NvcError):
    """A Meshcat server, recording or plot could not be made from the given inputs."""


class PeerError(NvcError):
    """An optional peer benchmark (e.g. Crocoddyl in its own interpreter) failed."""


class PeerNotFound(PeerError):
    """A peer benchmark's runner is not there: it is tooling of nvc_pin's source repository
    (``benchmarks/peers/``), which an installed wheel does not ship. ``path`` is where it was looked for."""

    def __init__(self, path):
        self.path = path
        super().__init__(f"the Crocoddyl peer's runner {path} is not there: the peer benchmarks are part of "
                         "nvc_pin's source repository (benchmarks/peers/), not of the installed package; "
                         "run the bench from a clone (pip install -e .)")


class NativeUnavailable(NvcError, RuntimeError):
    """A compiled path that was asked for explicitly (e.g. ``generated=True``) is not available;
    the message says why."""


class MissingDependency(NvcError, ImportError):
    """An optional package that a feature needs is not installed, or is older than the feature needs
    (``installed`` and ``required`` are then set, e.g. ``"3.2.0"`` and ``">=3.3.4"``); the message
    names the pip extra."""

    def __init__(self, package: str, extra: str, feature: str = "", installed: str | None = None,
                 required: str | None = None):
        self.package = package
        self.extra = extra
        self.installed, self.required = installed, required
        what = f" (needed by {feature})" if feature else ""
        if installed is None:
            message = f"{package} is not installed{what}; pip install \"nvc_pin[{extra}]\""
        else:
            who = feature or "nvc_pin"
            message = (f"{package} {installed} is installed, {who} needs {package}{required}; "
                       f"pip install -U \"nvc_pin[{extra}]\"")
        super().__init__(message, name=package)


class NoStabilisingSolution(InvalidParameter):
    """The discrete LQR at a goal has no stabilising solution: a mode of the linearised step on or
    outside the unit circle that the inputs cannot move (``cause="inputs"``: not stabilisable) or
    that the running weight ``Q`` does not weigh (``cause="weights"``: not detectable).

    Attributes:
        eigenvalue: that mode's eigenvalue of the step's ``A`` (``None`` with ``cause="solver"``: none
            is marginal, the solver failed on conditioning).
        cause: ``"inputs"``, ``"weights"`` or ``"solver"``.
        mode: the mode by state coordinate (``"0.97 slider velocity + 0.24 hinge velocity"``).
        spectral_radius: of the closed loop of the solver's answer (``None``: it gave none).
    """

    def __init__(self, eigenvalue: complex | None, cause: str, mode: str, spectral_radius: float | None,
                 what: str, valid: str):
        self.eigenvalue, self.cause, self.mode, self.spectral_radius = eigenvalue, cause, mode, spectral_radius
        self.name, self.value, self.valid = "terminal value", mode, valid
        NvcError.__init__(self, f"no stabilising LQR terminal value at this goal: {what}; expected {valid}")


class ModelMismatch(URDFError):
    """The URDF a simulator loaded is not the robot the controller was built from: a joint's type,
    axis or place, or the mass, centre of mass or inertia it moves, differs.

    Attributes:
        source: the simulator's URDF; joint: the joint by name; quantity: what differs;
        simulator_value, robot_value: both values (text, with units); valid: what would be accepted.
    """

    def __init__(self, source: str, joint: str, quantity: str, simulator_value: str, robot_value: str, valid: str):
        self.source, self.joint, self.quantity, self.valid = source, joint, quantity, valid
        self.simulator_value, self.robot_value = simulator_value, robot_value
        self.reason = f"joint {joint!r}: {quantity} is {simulator_value} in MuJoCo and {robot_value} in the robot's model"
        NvcError.__init__(self, f"MuJoCo's model of {source!r} is not the robot's: {self.reason}; expected {valid}")
