"""Receding-horizon feedback shared by every controller of nvc_pin.

At each control step (``ts = dt``) the default control ``v`` is the previous plan
shifted by one step (its last control repeated), the controller improves it from the
measured state, and the first control is applied. ``u = controller(t, x)``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidLimits, InvalidParameter, NvcError
from ..ocp.problem import ControlProblem
from ..validation import as_limit_vector, check_count
from .loop_state import LoopState, copied, take
from .status import UpdateStatus
from .torque_law import HeldTorque


@dataclass
class UpdateInfo:
    """What one control update did.

    Attributes:
        J_default: cost of the default (shifted) plan.
        J: cost of the plan kept.
        accepted: whether the update changed the plan.
        backtracks: line-search reductions tried (``-1`` when none was accepted).
        iterations: iterations run.
        status: an :class:`~nvc_pin.control.status.UpdateStatus` (``NO_DECREASE`` and ``NONFINITE``
            keep the default control).
        seconds: wall time of the update [s].
        evaluations: cost evaluations of the line searches (every candidate rolled out).
        beta0: the first ``beta`` of the last line search (``0``: Algorithm I; larger with NVC's
            step memory); ``None`` when no line search ran.
        decrease_ratio: the last accepted step's actual over its first-order predicted decrease
            (eq. (12)), as NVC's step memory keeps it; ``None`` without the step memory or when
            nothing was accepted.
        qp_fallback: why the box QP (``saturation="qp"``) failed on this update, which then used
            clipping; ``None`` when it did not fail (or no QP ran).
        compiled: whether the whole update ran in the compiled kernel.
    """

    J_default: float = float("nan")
    J: float = float("nan")
    accepted: bool = False
    backtracks: int = -1
    iterations: int = 0
    status: UpdateStatus = UpdateStatus.OK
    seconds: float = 0.0
    evaluations: int = 0
    beta0: int | None = None
    decrease_ratio: float | None = None
    qp_fallback: str | None = None
    compiled: bool = False


class RecedingHorizonController:
    """Base class: owns the plan, the limits and the shift; subclasses implement :meth:`improve`.

    Args:
        problem: the finite-horizon problem (horizon ``T``, step ``dt`` = control period).
        u_min, u_max: control limits (nu,); default the robot's.
        U_init: initial plan (N, nu); default zeros clipped into the limits.
    """

    name = "base"

    def __init__(
        self,
        problem: ControlProblem,
        *,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        U_init: npt.ArrayLike | None = None,
    ):
        self.problem = problem
        robot = problem.robot
        nu = robot.nu
        lo = robot.u_min if u_min is None else as_limit_vector(u_min, nu, "u_min")
        hi = robot.u_max if u_max is None else as_limit_vector(u_max, nu, "u_max")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise InvalidLimits(f"need u_min <= u_max without NaN; got u_min={lo.tolist()}, u_max={hi.tolist()}")
        self.u_min, self.u_max = np.asarray(lo, float), np.asarray(hi, float)
        self._U_init = None if U_init is None else problem.check_controls(U_init, "U_init")
        self.reset()

    @property
    def dt(self) -> float:
        """Control period ``ts`` = the problem's step [s]."""
        return self.problem.dt

    def reset(self) -> None:
        """Forget the plan (the next call starts from ``U_init``)."""
        N, nu = self.problem.N, self.problem.robot.nu
        U = np.zeros((N, nu)) if self._U_init is None else self._U_init.copy()
        self.plan = np.clip(U, self.u_min, self.u_max)
        self._started = False
        self.last_info = UpdateInfo()
        #: the control the last call returned (nu,), ``None`` before the first
        self.last_control: np.ndarray | None = None

    @property
    def started(self) -> bool:
        """Whether a control step has run since :meth:`reset` (the next call shifts the plan first).
        Settable, to restore a snapshot of the loop."""
        return self._started

    @started.setter
    def started(self, value: bool) -> None:
        self._started = bool(value)

    def shift(self) -> None:
        """Default control of the next step: the plan shifted by one step."""
        self.plan[:-1] = self.plan[1:]

    # ------------------------------------------------------------- loop state
    def snapshot(self) -> LoopState:
        """What this controller carries to its next control step, as copied arrays
        (:mod:`~nvc_pin.control.loop_state`): ``plan`` (N, nu), ``started`` (0 or 1) and each
        subclass's memory. :meth:`restore` puts it back."""
        return copied(self.loop_memory())

    def restore(self, state: Mapping[str, npt.ArrayLike]) -> None:
        """Continue from ``state``, a :meth:`snapshot` of this controller or of one with the same
        problem and settings (e.g. loaded from an ``.npz``): the next call runs the control step that
        the snapshot's controller would have run. Nothing changes when ``state`` is refused.

        Raises:
            InvalidParameter: an entry is missing, or is not one of this controller's.
            ShapeError, NonFiniteError: an entry of the wrong shape, or not finite.
        """
        before = self.snapshot()
        rest = dict(state)
        try:
            self.recall_loop_memory(rest)
            if rest:
                raise InvalidParameter(f"{type(self).__name__} state", sorted(rest),
                                       f"only the entries of its snapshot(): {', '.join(sorted(before))}")
        except NvcError:
            self.recall_loop_memory(dict(before))
            raise

    def loop_memory(self) -> dict:
        """The loop state by name, not copied (the hook of :meth:`snapshot`: a controller with a
        memory of its own extends it; ``None``: no value yet)."""
        return {"plan": self.plan, "started": float(self._started)}

    def recall_loop_memory(self, state: dict) -> None:
        """Take this class's entries out of ``state`` and set them (the hook of :meth:`restore`: a
        controller with a memory of its own takes its entries, then calls this)."""
        owner = type(self).__name__
        self.plan = take(state, "plan", (self.problem.N, self.problem.robot.nu), owner=owner)
        self._started = bool(take(state, "started", (), owner=owner))
        self.last_info = UpdateInfo()

    def __call__(self, t: float, x: npt.ArrayLike) -> np.ndarray:
        """Feedback: the control (nu,) to apply over ``[t, t + dt]`` from state ``x``."""
        x0 = self.problem.check_x0(x)
        if self._started:
            self.shift()
        self._started = True
        t0 = time.perf_counter()
        U, info = self.improve(x0, self.plan.copy())
        if U is None or not np.isfinite(U).all():
            info.status = UpdateStatus.NONFINITE
            info.accepted = False
            U = self.plan
        self.plan = np.minimum(np.maximum(U, self.u_min), self.u_max)
        info.seconds = time.perf_counter() - t0
        self.last_info = info
        self.last_control = self.plan[0].copy()
        return self.plan[0].copy()

    # ----------------------------------------------------- between updates
    @property
    def steps_per_update(self) -> int:
        """Model steps of the plan per control update: 1 (the update period is the problem's ``dt``)."""
        return 1

    def between_updates(self, samples: int = 1, delay: int = 0):
        """The torque law ``u = law(i, x)`` between the last update and the next
        (:mod:`~nvc_pin.control.torque_law`): here a zero-order hold of the control the last call
        returned (a controller with feedback gains overrides it).

        Args:
            samples: torque samples per update period (``i = 0 .. samples - 1``), >= 1.
            delay: update periods between the update and the period the law acts over (an
                actuation delay), >= 0; a hold is the same law for any delay.

        Raises:
            InvalidParameter: before the first call, or a count out of range.
        """
        check_count("samples", samples, 1)
        check_count("delay", delay, 0)
        if self.last_control is None:
            raise InvalidParameter("controller", f"{type(self).__name__} before its first update",
                                   "a controller called once (u = controller(t, x)) before between_updates()")
        return HeldTorque(self.last_control)

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """Return an improved plan from the default ``V`` (subclasses)."""
        raise NotImplementedError

    # helpers for subclasses ---------------------------------------------------
    def line_search(self, x0, V, J_v, candidate, k: float, max_backtracks: int, dJ_min: float, beta0: int = 0,
                    speculate: bool | None = None):
        """Algorithm I's backtracking: ``u = candidate(k^beta)`` for ``beta = 0, 1, ...``
        until ``J(v) - J(u) > dJ_min``; returns ``(U, J, beta)`` or ``(V, J_v, -1)``.
        ``beta0 > 0`` starts the search at a smaller step (the step memory of :class:`NVC`).

        With a discretization that has the shift memo, the first candidate is evaluated by a
        derivative sweep: when it is accepted (most steps), the next control step's
        derivative sweep costs one step instead of ``N``. The cost values are the same.
        ``speculate=False`` turns that off (a controller that needs no derivative sweep)."""
        if speculate is None:
            speculate = self.problem.discretization.shift_memo
        self.evaluations = 0
        for beta in range(beta0, max_backtracks + 1):
            U = candidate(k**beta)
            self.evaluations += 1
            J_u = self.problem.evaluate_cost_by_sweep(x0, U) if (speculate and beta == beta0) else self.problem.evaluate_cost(x0, U)
            if np.isfinite(J_u) and J_v - J_u > dJ_min:
                return U, J_u, beta
        return V, J_v, -1


def check_unit_interval(name: str, value: float) -> float:
    """A number strictly between 0 and 1."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(name, value, "a number in (0, 1)") from None
    if not (0.0 < number < 1.0):
        raise InvalidParameter(name, value, "a number in (0, 1)")
    return number
