"""Pieces of NVC's line search (Algorithm I) and of its iterations within a control step.

:func:`interpolated_beta` is the interpolated second candidate (``first_step="interpolate"``),
:func:`decrease_ratio` the actual over eq. (12)'s first-order decrease that the step memory and
``iterate="until_fit"`` test; both have the same formulas in the compiled update
(``feedback_nvc_update`` in ``nvc_pin/backends/native/euler_sweeps.cpp``, :mod:`nvc_pin.control.compiled_update`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidParameter
from ..validation import positive_float

#: when NVC stops iterating within a control step (see ``NVC(iterate=...)``)
ITERATE = ("always", "until_fit")
#: the second candidate of a line search (see ``NVC(first_step=...)``)
FIRST_STEPS = ("full", "interpolate")


def check_iteration_options(iterate: str, first_step: str, fit_ratio: float) -> tuple[str, str, float]:
    """``(iterate, first_step, fit_ratio)`` checked (see :class:`NVC`); valid on every rollout.

    Raises:
        InvalidParameter: an unknown option, or ``fit_ratio`` outside (0, 1].
    """
    if iterate not in ITERATE:
        raise InvalidParameter("iterate", iterate, f"one of {list(ITERATE)}")
    if first_step not in FIRST_STEPS:
        raise InvalidParameter("first_step", first_step, f"one of {list(FIRST_STEPS)}")
    ratio = positive_float(fit_ratio, "fit_ratio")
    if ratio > 1.0:
        raise InvalidParameter("fit_ratio", fit_ratio, "a number in (0, 1]")
    return iterate, first_step, ratio


def interpolated_beta(J: float, predicted: float, step: float, J_step: float, k: float, following: int) -> int:
    """The next ``beta`` of a line search whose first candidate, at ``step = k^beta0``, failed.

    The parabola ``phi(s) = J - predicted s + c s^2`` has eq. (12)'s slope at ``s = 0``
    (``predicted``: the full step's first-order decrease) and passes through ``J_step`` at ``step``;
    the result is the first ``beta >= following`` with ``k^beta`` at most its minimiser
    ``predicted / (2 c)``, or ``following`` when ``phi`` is not convex or ``J_step`` not finite:
    the halvings the model says would fail are skipped (the same formula as the compiled loop).
    """
    if not (np.isfinite(J_step) and predicted > 0.0):
        return following
    c = (J_step - J + predicted * step) / (step * step)
    if not c > 0.0:
        return following
    s_star = predicted / (2.0 * c)
    if not s_star > 0.0:
        return following
    beta = np.ceil(np.log(s_star) / np.log(k) - 1e-9)
    return int(min(beta, 1e6)) if beta > following else following


def decrease_ratio(p: np.ndarray, dt: float, U_new: np.ndarray, U: np.ndarray, J: float, J_new: float) -> float:
    """The actual decrease ``J - J_new`` over eq. (12)'s first-order one ``-dt sum_k p_k^T (u_k - v_k)``
    (0 when that is not positive)."""
    pred = -dt * float(np.einsum("ki,ki->", p, U_new - U))
    return (J - J_new) / pred if pred > 0 else 0.0


@dataclass
class StepMemory:
    """NVC's step memory (``step_memory=True``), shared by the Python loop and its compiled twin.

    Attributes:
        beta_prev: the last accepted ``beta`` (0 before any).
        last_ratio: that step's actual over its first-order predicted decrease (eq. (12)).
    """

    beta_prev: int = 0
    last_ratio: float = 1.0

    def first_beta(self, grow_ratio: float) -> int:
        """A line search's first ``beta``: ``beta_prev - 1`` (one step longer) when the last accepted step
        achieved at least ``grow_ratio`` of its predicted decrease, else ``beta_prev`` (a trust region)."""
        return max(0, self.beta_prev - 1) if self.last_ratio >= grow_ratio else self.beta_prev

    def forget(self) -> None:
        """Back to no accepted step."""
        self.beta_prev, self.last_ratio = 0, 1.0
