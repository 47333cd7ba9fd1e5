"""What a control update did, as a typed status (:attr:`UpdateInfo.status <nvc_pin.control.base.UpdateInfo>`)."""

from __future__ import annotations

from ..text_enum import TextEnum


class UpdateStatus(TextEnum):
    """The outcome of one control update. Members compare equal to their string values
    (``UpdateStatus.OK == "ok"``), so records written as text read back the same.

    * ``OK``: a plan was computed (improved, or kept because it was already the best found).
    * ``CONVERGED``: the search direction vanished (nothing left to improve).
    * ``NO_DECREASE``: no step of the line search decreased the cost; the default plan is kept.
    * ``NONFINITE``: the cost or the gradient was not finite; the default plan is kept.
    """

    OK = "ok"
    CONVERGED = "converged"
    NO_DECREASE = "no_decrease"
    NONFINITE = "nonfinite"
