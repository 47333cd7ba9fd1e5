"""The optimal control problem: the cost (its contract :class:`Cost`), the terminal value and :class:`~.problem.ControlProblem` (rollout, discrete adjoint, mode insertion gradient)."""

from .cost_base import Cost

__all__ = ["Cost"]
