"""Controllers on a :class:`~nvc_pin.ocp.problem.ControlProblem`, all receding-horizon feedback."""

from .base import RecedingHorizonController, UpdateInfo
from .nvc import NVC
from .nvc_settings import NVCSettings
from .status import UpdateStatus

__all__ = ["NVC", "NVCSettings", "RecedingHorizonController", "UpdateInfo", "UpdateStatus"]
