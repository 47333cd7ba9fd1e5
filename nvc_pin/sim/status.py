"""How a closed-loop run ended, as a typed status (:attr:`SimulationResult.status <nvc_pin.sim.result.SimulationResult>`)."""

from __future__ import annotations

from ..text_enum import TextEnum


class RunStatus(TextEnum):
    """The end of a run. Members compare equal to their string values (``RunStatus.COMPLETED ==
    "completed"``); the run's ``reason`` says why it ended early.

    * ``COMPLETED``: the whole duration ran.
    * ``DIVERGED``: a non-finite state, or a velocity above the run's limit.
    * ``STOPPED``: the run's stop predicate fired (e.g. the biped fell).
    """

    COMPLETED = "completed"
    DIVERGED = "diverged"
    STOPPED = "stopped"


def status_text(status: RunStatus, reason: str) -> str:
    """The status as one line of text, as JSON records hold it: ``"completed"``,
    ``"diverged: <reason>"``, or the stop predicate's reason (e.g. ``"fell: ... at t = 3.20 s"``)."""
    if status is RunStatus.COMPLETED:
        return "completed"
    if status is RunStatus.DIVERGED:
        return f"diverged: {reason}"
    return reason
