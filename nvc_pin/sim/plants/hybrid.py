"""A hybrid (legged) system as a plant: its discretization stepped over each control period.

:class:`HybridPlant` drives a :class:`~nvc_pin.dynamics.hybrid.HybridDiscretization` (for the
biped: RK4 on a few substeps per period, impacts located inside each substep). It reports the
touchdowns of each step and the stance force (:class:`~nvc_pin.sim.plants.ContactPlant`) and takes
pushes (:class:`~nvc_pin.sim.plants.ForcedPlant`): a generalized force held over the period (the
compiled step takes it) or a function of ``q`` (the Python path).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...dynamics.hybrid import HybridDiscretization


class HybridPlant:
    """A :class:`~nvc_pin.dynamics.hybrid.HybridDiscretization` as a plant.

    Args:
        discretization: the hybrid system's step; its step is the control period.
        record: extra entries of :meth:`describe` (e.g. a parameter change of the plant's model).

    Attributes:
        ts: control period [s] (the discretization's step).
    """

    name = "hybrid"

    def __init__(self, discretization: HybridDiscretization, record: dict | None = None):
        self.discretization = discretization
        self.ts = float(discretization.dt)
        self.record = dict(record or {})
        discretization.record_contact_force = True

    @property
    def model(self):
        """The plant's Pinocchio model."""
        return self.discretization.model

    @property
    def uses_native(self) -> bool:
        """Whether the compiled hybrid step runs."""
        return bool(self.discretization.uses_native)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The state one control period after ``x`` under the constant ``u``, impacts included."""
        self.discretization.events = []
        return self.discretization.step(x, u)

    def reset(self, x0: npt.ArrayLike) -> None:
        """Nothing to reset: the plant keeps no state between steps."""

    def touchdowns(self) -> list[float]:
        """Times [s] into the last period of its impacts."""
        return [s for _, s in self.discretization.events]

    def stance_force(self) -> np.ndarray:
        """The stance contact force (3,) [N] of the last step."""
        return self.discretization.contact_force.copy()

    def set_external_force(self, tau) -> None:
        """A push (see :class:`~nvc_pin.sim.plants.ForcedPlant`): an array is held over each
        period (``stance.tau_hold``), a function of ``q`` is evaluated with the dynamics
        (``stance.tau_ext``, the Python path); ``None`` removes it."""
        stance = self.discretization.system.stance
        if tau is None:
            stance.tau_ext = stance.tau_hold = None
        elif callable(tau):
            stance.tau_hold, stance.tau_ext = None, tau
        else:
            stance.tau_ext, stance.tau_hold = None, np.asarray(tau, dtype=float)

    def describe(self) -> dict:
        """``{"plant": "hybrid", "scheme", "substeps", **record, "compiled"}``."""
        d = self.discretization
        return {"plant": "hybrid", "scheme": d.flow.name, "substeps": d.substeps, **self.record,
                "compiled": self.uses_native}
