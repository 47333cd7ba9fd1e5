"""NVC's options as one frozen, validated object (:class:`NVCSettings`); :class:`~nvc_pin.control.nvc.NVC`
documents what each does."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy.typing as npt

from ..exceptions import InvalidParameter
from ..validation import check_count, positive_float
from .base import check_unit_interval
from .line_search import check_iteration_options
from .saturation import SATURATIONS

#: the rollouts eq. (8) acts on
ROLLOUTS = ("open", "feedback")


@dataclass(frozen=True, eq=False)
class NVCSettings:
    """The options of :class:`~nvc_pin.control.nvc.NVC` (see there), checked when made.

    ``R`` and ``feedback_weight`` are checked against the robot by the controller (they need
    ``nu``); everything else here.

    Raises:
        InvalidParameter: a value out of range, an unknown option string (the message lists the
            valid ones), or a feedback-only option with the open rollout.
    """

    R: npt.ArrayLike = 0.2
    gamma: float = 0.1
    k: float = 0.5
    saturation: Literal["clip", "stretch", "scale", "qp"] = "clip"
    variant: Literal["update", "control"] = "update"
    alpha: Literal["gamma", "eq16"] = "gamma"
    max_backtracks: int = 12
    dJ_min: float = 0.0
    iterations: int = 1
    qp_solver: str = "proxqp"
    converged_tol: float = 1e-12
    iterate: Literal["always", "until_fit"] = "always"
    fit_ratio: float = 0.5
    first_step: Literal["full", "interpolate"] = "full"
    step_memory: bool = False
    grow_ratio: float = 0.0
    rollout: Literal["open", "feedback"] = "open"
    feedback_weight: npt.ArrayLike = 20.0
    gain_every: int = 1

    def __post_init__(self) -> None:
        if self.rollout not in ROLLOUTS:
            raise InvalidParameter("rollout", self.rollout, f"one of {list(ROLLOUTS)}")
        if self.saturation not in (*SATURATIONS, "qp"):
            raise InvalidParameter("saturation", self.saturation, f"one of {[*SATURATIONS, 'qp']}")
        if self.variant not in ("update", "control"):
            raise InvalidParameter("variant", self.variant, "'update' (eq. (8)) or 'control' (eq. (15))")
        if self.alpha not in ("gamma", "eq16"):
            raise InvalidParameter("alpha", self.alpha, "'gamma' or 'eq16'")
        iterate, first_step, fit_ratio = check_iteration_options(self.iterate, self.first_step, self.fit_ratio,
                                                                 self.rollout)
        checked = {
            "gamma": positive_float(self.gamma, "gamma"),
            "k": check_unit_interval("k", self.k),
            "max_backtracks": check_count("max_backtracks", self.max_backtracks, 0),
            "iterations": check_count("iterations", self.iterations, 1),
            "dJ_min": positive_float(self.dJ_min, "dJ_min", allow_zero=True),
            "converged_tol": positive_float(self.converged_tol, "converged_tol", allow_zero=True),
            "iterate": iterate, "first_step": first_step, "fit_ratio": fit_ratio,
            "step_memory": bool(self.step_memory),
            "grow_ratio": positive_float(self.grow_ratio, "grow_ratio", allow_zero=True),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, base: NVCSettings | None = None, **changes) -> NVCSettings:
        """``base`` (default the defaults) with ``changes``.

        Raises:
            InvalidParameter: a name that is not an option (the message lists them), or a bad value.
        """
        names = [f.name for f in fields(cls)]
        unknown = [n for n in changes if n not in names]
        if unknown:
            raise InvalidParameter("NVC option", unknown[0], f"one of {', '.join(names)}")
        values = {n: getattr(base, n) for n in names} if base is not None else {}
        values.update(changes)
        return cls(**values)

    @property
    def compiled_feedback(self) -> bool:
        """Eq. (8) with ``alpha_d = -gamma J`` and clipping on the feedback rollout: the setting
        whose whole update is one compiled call when it builds."""
        return (self.saturation == "clip" and self.variant == "update" and self.alpha == "gamma"
                and self.rollout == "feedback")

    @property
    def compiled_open(self) -> bool:
        """The same setting on the open rollout (the compiled costates and eq. (8) apply)."""
        return (self.saturation == "clip" and self.variant == "update" and self.alpha == "gamma"
                and self.rollout == "open")
