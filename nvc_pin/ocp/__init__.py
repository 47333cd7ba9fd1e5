"""The optimal control problem: the cost, the terminal value and :class:`~.problem.ControlProblem` (rollout, discrete adjoint, mode insertion gradient)."""
