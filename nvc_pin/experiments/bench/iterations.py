"""Time per iteration of NVC and of our box-constrained iLQR on one random goal-reaching problem.

Both controllers are timed on the same problem (:func:`scaling_problem`), each update running
:data:`ITERATIONS` accepted iterations (an update that does not is refused with a
:class:`~nvc_pin.exceptions.SolverError`); times are wall-clock [ms] per iteration.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ...exceptions import SolverError
from .timing import median_ms, python_floor_ms

#: iterations per timed update in :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms`
ITERATIONS = 5


def scaling_problem(robot, N: int, dt: float, *, backend: str = "auto",
                    generated: bool | Literal["auto"] = "auto"):
    """``(problem, x0, V)``: the random goal-reaching problem of ``N`` steps of ``dt`` [s] that
    both :func:`nvc_iteration_ms` and :func:`ilqr_iteration_ms` time (fixed seed: the same
    goal, ``Q = P = 1``, initial state and default control ``V = 0`` for every call), on the
    model's generated step where it can be made (``generated``, see :class:`SemiImplicitEuler`);
    ``backend`` of its cost and discretization (``"python"``: the Python path, timed as such)."""
    from ...dynamics.discretization import SemiImplicitEuler
    from ...model.manifold import StateManifold
    from ...ocp.cost import QuadraticCost
    from ...ocp.problem import ControlProblem

    rng = np.random.default_rng(0)
    S = StateManifold(robot)
    cost = QuadraticCost(robot, Q=1.0, x_goal=S.random_state(rng, 0.0), P=1.0, backend=backend)
    disc = SemiImplicitEuler(robot, dt, backend=backend, generated=generated)
    problem = ControlProblem(robot, cost, N * dt, dt, discretization=disc)
    x0 = S.random_state(rng, 0.1)
    V = np.zeros((N, robot.nu))
    return problem, x0, V


def nvc_iteration_ms(robot, N: int, dt: float, repeats: int, *, backend: str = "auto",
                     setup=None) -> tuple[float, float]:
    """``(NVC iteration, Python floor)`` [ms] on a random goal-reaching problem of ``N`` steps.

    One NVC iteration = discrete adjoint + eq. (8) + one line-search candidate (a tiny
    ``gamma`` makes the full step acceptable, so every iteration does the same work). On
    Pinocchio's algorithms the candidate is evaluated by a derivative sweep that the next
    iteration's adjoint reuses; on the generated step by a rollout, and the next iteration's
    adjoint rolls out again and runs the vector-Jacobian products. The time is the mean over
    ``ITERATIONS`` iterations of one update, the first of which also pays a full adjoint.

    Args:
        backend: of the problem built here (:func:`scaling_problem`); ``"python"`` times the Python path.
        setup: ``(problem, x0, V)`` of :func:`scaling_problem` to time on (built here when ``None``).

    Raises:
        SolverError: the update does not run ``ITERATIONS`` accepted iterations.
    """
    problem, x0, V = scaling_problem(robot, N, dt, backend=backend) if setup is None else setup
    update = nvc_update(robot, N, dt, (problem, x0, V))
    t_it = median_ms(update, repeats) / ITERATIONS
    return t_it, python_floor_ms(robot, x0, V, dt, max(3, repeats // 2))


def nvc_update(robot, N: int, dt: float, setup):
    """The timed NVC update of :func:`nvc_iteration_ms` as a function of no argument, checked
    once (:class:`SolverError` when it does not run ``ITERATIONS`` accepted iterations)."""
    from ...control import NVC

    problem, x0, V = setup
    ctl = NVC(problem, R=1.0, gamma=1e-9, max_backtracks=0, iterations=ITERATIONS)
    _, info = ctl.improve(x0, V)
    if not (info.accepted and info.iterations == ITERATIONS and np.isfinite(info.J)):
        raise SolverError(f"the timed NVC update on {robot.name!r} (N = {N}, dt = {dt} s) did not run "
                          f"{ITERATIONS} accepted iterations (status {info.status!r}, J = {info.J}): "
                          "a smaller dt keeps its rollout finite")
    return lambda: ctl.improve(x0, V)


def ilqr_iteration_ms(robot, N: int, dt: float, repeats: int, *, setup=None) -> tuple[float, float]:
    """``(iLQR iteration [ms], forward passes per iteration)`` of our box-constrained iLQR
    (:class:`~nvc_pin.control.baselines.ilqr.ILQR`, compiled passes when they build, the robot's
    limits) on the problem of :func:`nvc_iteration_ms`.

    One iLQR iteration = derivative sweep of the horizon (step Jacobians and cost derivatives)
    + Riccati backward pass with the box-QP feedforward + forward pass(es) of the line search.
    The timed update is ``mode="unlimited"`` with ``tol = 0``, capped at ``ITERATIONS``
    iterations, from a reset controller (``mu = mu_init``), so every call does the same work;
    the time is the median update over ``ITERATIONS``.

    Args:
        setup: ``(problem, x0, V)`` of :func:`scaling_problem` (built here when ``None``).

    Raises:
        SolverError: an update (the warm-up and every timed one are checked) does not run
            ``ITERATIONS`` accepted iterations.
    """
    setup = scaling_problem(robot, N, dt) if setup is None else setup
    update, finish = ilqr_update(robot, N, dt, setup)
    t_it = median_ms(update, repeats, warmup=0) / ITERATIONS
    return t_it, finish()


def ilqr_update(robot, N: int, dt: float, setup):
    """``(update, finish)``: the timed iLQR update of :func:`ilqr_iteration_ms` as a function
    of no argument (its warm-up run and checked here), and ``finish()``, which checks every
    run since and returns the forward passes per iteration (:class:`SolverError` when an
    update did not run ``ITERATIONS`` accepted iterations)."""
    from ...control.baselines.ilqr import ILQR

    class CountedILQR(ILQR):
        """ILQR that counts its accepted iterations and forward passes since :meth:`reset`."""

        def reset(self) -> None:
            super().reset()
            self.accepted_iterations = self.forward_passes = 0

        def iterate(self, *args, **kwargs):
            out = super().iterate(*args, **kwargs)
            self.accepted_iterations += bool(out[2])
            return out

        def forward_pass(self, *args, **kwargs):
            self.forward_passes += 1
            return super().forward_pass(*args, **kwargs)

    problem, x0, V = setup
    ctl = CountedILQR(problem, mode="unlimited", max_iterations=ITERATIONS, tol=0.0)
    runs = []

    def update() -> None:
        ctl.reset()
        info = ctl.improve(x0, V)[1]
        runs.append((ctl.accepted_iterations, ctl.forward_passes, info, ctl.mu))

    def finish() -> float:
        for accepted, _, info, mu in runs:
            if not (accepted == ITERATIONS == info.iterations and np.isfinite(info.J)):
                raise SolverError(f"the timed iLQR update on {robot.name!r} (N = {N}, dt = {dt} s) did not run "
                                  f"{ITERATIONS} accepted iterations ({accepted} accepted of {info.iterations}, "
                                  f"status {info.status!r}, J = {info.J}, mu = {mu:.3g})")
        return float(np.median([r[1] for r in runs])) / ITERATIONS

    update()  # the warm-up, checked before paying for the timed calls
    finish()
    return update, finish

