"""NVC's options as one frozen, validated object (:class:`NVCSettings`); :class:`~nvc_pin.control.nvc.NVC`
documents what each does.

The presets are constructors: :meth:`NVCSettings.robust` (the cart-pole's default, for plants that
are not the controller's model), :meth:`NVCSettings.paper` (Table II's cart-pole controller) and
:meth:`NVCSettings.biped` (Table II's biped controller); each takes changes
(``NVCSettings.robust(gamma=2.0)``), and :meth:`NVCSettings.replace` changes any settings.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
import numpy.typing as npt

from ..backends.choice import check_backend
from ..exceptions import InvalidParameter
from ..validation import check_count, positive_float
from .base import check_unit_interval
from .line_search import check_iteration_options
from .saturation import SATURATIONS

#: the rollouts eq. (8) acts on
ROLLOUTS = ("open", "feedback")
#: how ``v + w`` meets the limits: Proposition 2's saturations and the box-constrained update
SATURATION_CHOICES = (*SATURATIONS, "qp")


@dataclass(frozen=True, eq=False)
class NVCSettings:
    """The options of :class:`~nvc_pin.control.nvc.NVC` (see there), checked when made.

    ``R`` and ``feedback_weight`` are checked against the robot by the controller (they need
    ``nu``); everything else here. The defaults are Algorithm I verbatim on the open rollout;
    :meth:`robust`, :meth:`paper` and :meth:`biped` are the measured settings of the examples.
    Two settings are equal when every field is (arrays entry by entry); :meth:`as_dict` is the
    JSON-ready form.

    Attributes:
        backend: which implementation of the rollout and update runs: chosen once per controller;
            ``"compiled"`` raises when it cannot run compiled. One of ``"auto"``, ``"python"``,
            ``"compiled"`` (:data:`~nvc_pin.backends.choice.BACKENDS`).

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
    backend: Literal["auto", "python", "compiled"] = "auto"

    def __post_init__(self) -> None:
        check_backend(self.backend, "NVCSettings")
        if self.rollout not in ROLLOUTS:
            raise InvalidParameter("rollout", self.rollout, f"one of {list(ROLLOUTS)}")
        if self.saturation not in SATURATION_CHOICES:
            raise InvalidParameter("saturation", self.saturation, f"one of {list(SATURATION_CHOICES)}")
        if self.variant not in ("update", "control"):
            raise InvalidParameter("variant", self.variant, "'update' (eq. (8)) or 'control' (eq. (15))")
        if self.alpha not in ("gamma", "eq16"):
            raise InvalidParameter("alpha", self.alpha, "'gamma' or 'eq16'")
        iterate, first_step, fit_ratio = check_iteration_options(self.iterate, self.first_step, self.fit_ratio)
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

    def replace(self, **changes) -> NVCSettings:
        """These settings with ``changes`` (``NVCSettings.of(self, **changes)``).

        Raises:
            InvalidParameter: a name that is not an option (the message lists them), or a bad value.
        """
        return NVCSettings.of(self, **changes)

    # ------------------------------------------------------------- presets
    @classmethod
    def robust(cls, **changes) -> NVCSettings:
        """The *robust* setting, the cart-pole's default (:class:`~nvc_pin.systems.cartpole.CartPoleParams`),
        with ``changes``: the one that inverts on plants other than the controller's model (a finer
        integrator, MuJoCo, changed masses, sensor noise).

        Eq. (8) with ``gamma = 1`` (``alpha_d = -gamma J``) and ``R = 0.2`` on the pre-stabilised
        rollout ``u = sat(v + K (x (-) xbar))`` (``rollout="feedback"``,
        :mod:`nvc_pin.control.feedback_rollout`; gains weight 20, new every 10 control steps); up
        to three iterations per control step, stopping once the first-order model (eq. (12)) held
        on an accepted step (``iterate="until_fit"``, ``fit_ratio = 0.5``); Algorithm I's line
        search with ``k = 0.5`` and up to 25 halvings, whose second candidate is interpolated
        (``first_step="interpolate"``); no step memory (``grow_ratio = 0.6`` when it is turned on).
        On the cart-pole it goes with ``T = 1 s``, an LQR terminal value and a control cost
        ``R_u = 0.2`` (Section V-A's problem otherwise): the paper's open rollout never balances
        once the plant differs from the model, this one does.
        """
        base = dict(R=0.2, gamma=1.0, k=0.5, max_backtracks=25, iterations=3, iterate="until_fit", fit_ratio=0.5,
                    first_step="interpolate", step_memory=False, grow_ratio=0.6, rollout="feedback",
                    feedback_weight=20.0, gain_every=10)
        return cls.of(None, **{**base, **changes})

    @classmethod
    def paper(cls, **changes) -> NVCSettings:
        """Table II's cart-pole controller (Section V-A) with ``changes``: eq. (8) on the open
        single-shooting rollout (``rollout="open"``), ``R = 0.2``, with the NVC parameters the
        paper leaves open chosen on measurements: ``gamma = 0.003``, Algorithm I with ``k = 0.5``,
        up to 12 halvings from the full step (``first_step="full"``), one iteration per control
        step, and the step memory (``step_memory=True``: each line search starts at the last
        accepted step, one step longer when that step achieved at least ``grow_ratio = 0.6`` of its
        predicted decrease, eq. (12)).

        With Table II's problem (``T = 2.2 s``, ``Q`` only:
        :meth:`CartPoleParams.paper <nvc_pin.systems.cartpole.CartPoleParams.paper>`) it inverts
        the pole only when the plant is the controller's own model.
        """
        base = dict(R=0.2, gamma=0.003, k=0.5, max_backtracks=12, iterations=1, iterate="always", fit_ratio=0.5,
                    first_step="full", step_memory=True, grow_ratio=0.6, rollout="open", feedback_weight=20.0,
                    gain_every=10)
        return cls.of(None, **{**base, **changes})

    @classmethod
    def biped(cls, **changes) -> NVCSettings:
        """Table II's biped controller (Section V-B,
        :class:`~nvc_pin.experiments.biped.params.BipedParams`) with ``changes``: eq. (8) on the
        open rollout with ``gamma = 0.1``, ``R = 0.1``, Algorithm I with ``k = 0.5`` and up to 12
        halvings from the full step, no step memory, and three iterations per control step (the
        paper's loop: 1). More iterations take the plan further at each state the plant reports:
        with three, the biped walks 19 of 20 perturbed standing starts on seeds 0 and 3 and its push
        map is wider than with one (figures in ``docs/results/``). Each iteration costs a derivative
        sweep and a line search.
        """
        base = dict(R=0.1, gamma=0.1, k=0.5, max_backtracks=12, iterations=3, step_memory=False)
        return cls.of(None, **{**base, **changes})

    # -------------------------------------------------- comparison and JSON
    def as_dict(self) -> dict:
        """JSON-ready settings: ``{field: value}``, arrays (``R``, ``feedback_weight``) as (nested) lists."""
        return {f.name: _json_ready(getattr(self, f.name)) for f in fields(self)}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, NVCSettings):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self) -> int:  # from fields the checks make canonical (a float, an int, a string)
        return hash((self.gamma, self.iterations, self.rollout, self.backend))


def _json_ready(value):
    """A number, string or array-like as JSON's types (numpy scalars as Python's, arrays as nested lists)."""
    if isinstance(value, str) or value is None:
        return value
    return np.asarray(value).tolist()


def _same(a, b) -> bool:
    """Equal values, arrays entry by entry (shapes included)."""
    if isinstance(a, (bool, int, float, str)) and isinstance(b, (bool, int, float, str)):
        return a == b
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    except (TypeError, ValueError):
        return a == b
