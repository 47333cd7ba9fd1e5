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
from .torque import TorqueLaw, checked_torque, held_state, steps_per_sample, torque_samples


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
        self._x = np.full(discretization.robot.nx, np.nan)  # the state reached last (step_with without x)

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
        self._x = self.discretization.step(x, u)
        return self._x

    @property
    def steps_per_period(self) -> int:
        """Integration substeps per control period (each may hold an impact)."""
        return self.discretization.substeps

    def torque_samples(self, rate: float) -> int:
        """Torque samples per period of ``rate`` [Hz] (:func:`~nvc_pin.sim.plants.torque.torque_samples`).

        Raises:
            InvalidParameter: a rate whose period is not a whole number of substeps (the valid ones listed).
        """
        return torque_samples(rate, self.ts, self.steps_per_period, "hybrid plant")

    def step_with(self, law: TorqueLaw, x: np.ndarray | None = None, samples: int | None = None) -> np.ndarray:
        """The state one control period after ``x`` with the torque ``u = law(i, x_i)`` held over
        substeps ``i p .. (i + 1) p - 1`` (``p = substeps / samples``), impacts included.

        It runs the discretization's Python path (:meth:`HybridDiscretization.step_with
        <nvc_pin.dynamics.hybrid.HybridDiscretization.step_with>`: the compiled step holds one
        control per period), equal to :meth:`step` to rounding under a constant law. The law sees
        the states in the model's stance labelling, which an impact inside the period swaps: a
        feedback law around a nominal of the old labelling is only as good as the nominal.

        Args:
            law: ``law(i, x) -> u`` for ``i = 0 .. samples - 1``.
            x: the state to start from; default the one reset to or reached last.
            samples: torque samples per period, a divisor of the substeps; default every substep.

        Raises:
            InvalidParameter: ``samples`` not dividing the substeps, or no state to start from.
            ShapeError, NonFiniteError: a torque of another size, or with NaN or infinity.
        """
        x = held_state(x, self._x, "hybrid plant")
        samples, _ = steps_per_sample(samples, self.steps_per_period, "hybrid plant")
        nu = self.discretization.robot.nu
        self.discretization.events = []
        self._x = self.discretization.step_with(x, lambda i, xi: checked_torque(law, i, xi, nu), samples)
        return self._x

    def reset(self, x0: npt.ArrayLike) -> None:
        """Hold ``x0`` (the start of a :meth:`step_with` without a state); nothing else to reset."""
        self._x = np.array(x0, dtype=float)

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
