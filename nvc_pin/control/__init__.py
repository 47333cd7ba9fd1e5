"""Controllers on a :class:`~nvc_pin.ocp.problem.ControlProblem`, all receding-horizon feedback."""

from .base import RecedingHorizonController, UpdateInfo
from .nvc import NVC
from .status import UpdateStatus

__all__ = ["NVC", "RecedingHorizonController", "UpdateInfo", "UpdateStatus"]
