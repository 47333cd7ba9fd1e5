"""The horizon quantities of a :class:`~nvc_pin.ocp.problem.ControlProblem`: ``dJ/dU`` and the costates.

For a problem of ``N`` steps, ``J(x0, U)`` (the number the line search compares,
:meth:`~nvc_pin.ocp.problem.ControlProblem.cost`) is differentiated by central differences

* in every control ``U[k, i]``: ``dJ/dU`` (N, nu) [cost / unit u] against
  :meth:`~nvc_pin.ocp.problem.ControlProblem.adjoint`'s ``gradient`` (``F_u[k]^T rho[k+1] + dt R_u u_k``);
* in the tangent coordinates of the state at step ``k``, by the tail problem of ``N - k`` steps
  from ``X[k]`` under ``U[k:]``: ``rho[k]`` (2nv,) [cost / unit x] for ``k = 0`` and ``N - 1`` (eq. (6)
  on the grid: ``rho_k = F_x[k]^T rho_{k+1} + dt grad l(x_k)``).

The rounding of ``J`` is taken relative to ``m = |J| + sum_k |rho_k| s(x_k) + sum_k |dJ/du_k| s(u_k)``
[cost]: the value and every state's and control's own rounding carried to ``J`` (:mod:`.fd`; the
sizes ``s`` of :mod:`.samples`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..dynamics.discretization_base import Discretization
from ..model.manifold import StateManifold
from ..model.robot import Robot
from ..ocp.adjoint import AdjointSolution
from ..ocp.cost import QuadraticCost
from ..ocp.cost_base import Cost
from ..ocp.problem import ControlProblem
from .fd import CentralDifference, central_difference, jacobian_noise, tolerance
from .names import input_names, step_names, tangent_names
from .report import DerivativeRow, RowBuilder
from .samples import (
    control_sizes,
    generator,
    random_control,
    random_cost,
    random_state,
    tangent_sizes,
)


def cost_magnitude(robot: Robot, sol: AdjointSolution, U: np.ndarray) -> float:
    """``m`` [cost] of a trajectory (see the module)."""
    X = sol.X
    states = sum(float(np.abs(sol.rho[k]) @ tangent_sizes(robot, X[k])) for k in range(X.shape[0]))
    return abs(sol.J) + states + float(np.abs(sol.gradient).ravel() @ control_sizes(robot, U).ravel())


def gradient_entry(
    builder: RowBuilder,
    state: int,
    robot: Robot,
    cost: Callable[[np.ndarray], float],
    U: np.ndarray,
    sol: AdjointSolution,
    magnitude: float,
    safety: float,
    gradient_at: Callable[[np.ndarray], np.ndarray] | None = None,
) -> None:
    """Compare ``sol.gradient`` (N, nu) with central differences of ``cost(U)`` [cost]; the row's
    entries are named ``step k, u:<input>``. ``gradient_at(V)`` (the analytic gradient at ``V``)
    gives the analytic side's noise ``E`` (:func:`~.fd.jacobian_noise`); without it ``E = 0``."""
    N, gradient = U.shape[0], sol.gradient
    sizes = control_sizes(robot, U).ravel()
    fd = central_difference(lambda dz: cost(U + dz.reshape(U.shape)), sizes, seed=state)
    E = 0.0 if gradient_at is None else jacobian_noise(
        lambda dz: np.ravel(gradient_at(U + dz.reshape(U.shape)))[None, :], sizes, state)  # fmt: skip
    tol = tolerance(fd, np.array([magnitude]), safety, E)
    builder.add(state, gradient.reshape(1, -1), fd, tol, [""], step_names(N, input_names(robot)))


def costate_steps(N: int) -> list[int]:
    """The steps ``k`` whose ``rho[k]`` is checked: ``0`` (the whole recursion) and ``N - 1`` (the
    terminal gradient through one step); the ones between add little and cost a tail problem each."""
    return sorted({0, N - 1})


def costate_differences(problem: ControlProblem, X: np.ndarray, U: np.ndarray, seed: int) -> list[CentralDifference]:
    """Central differences of the tail costs from ``X[k]`` under ``U[k:]`` in ``X[k]``'s tangent
    coordinates, for each ``k`` of :func:`costate_steps` (see the module)."""
    robot, N, dt = problem.robot, problem.N, problem.dt
    S = StateManifold(robot)
    parts = []
    for k in costate_steps(N):
        tail = ControlProblem(robot, problem.cost_model, (N - k) * dt, dt, discretization=problem.discretization)
        xk, Uk = X[k].copy(), U[k:]
        parts.append(
            central_difference(
                lambda dz, xk=xk, Uk=Uk, tail=tail: tail.cost(S.integrate(xk, dz), Uk),
                tangent_sizes(robot, xk),
                seed=seed,
            )
        )
    return parts


def costate_entry(
    builder: RowBuilder,
    state: int,
    robot: Robot,
    parts: list[CentralDifference],
    sol: AdjointSolution,
    magnitude: float,
    safety: float,
    analytic: np.ndarray | float = 0.0,
) -> None:
    """Compare ``rho[k]`` with the tail differences ``parts`` (:func:`costate_differences`) in one
    comparison over the steps, so the scale is the largest costate entry checked."""
    steps = costate_steps(sol.rho.shape[0] - 1)
    tol = np.hstack([tolerance(p, np.array([magnitude]), safety) for p in parts]) + safety * np.asarray(analytic)
    fd = CentralDifference(
        np.hstack([p.D for p in parts]),
        np.hstack([p.truncation for p in parts]),
        np.concatenate([p.h for p in parts]),
        np.max([p.noise for p in parts], axis=0),
    )
    names = [f"step {k}, {name}" for k in steps for name in tangent_names(robot)]
    builder.add(state, sol.rho[steps].reshape(1, -1), fd, tol, [""], names)


def _adjoint_noise(problem: ControlProblem, x0: np.ndarray, U: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``E`` (:func:`~.fd.jacobian_noise`) of the adjoint's gradient (1, N nu) and of its checked
    costates (1, len(steps) 2nv), probed along one direction of ``U``."""
    steps, n = costate_steps(problem.N), U.size

    def both(dz):
        sol = problem.adjoint(x0, U + dz[:n].reshape(U.shape))
        return np.concatenate([sol.gradient.ravel(), sol.rho[steps].ravel()])[None, :]

    E = jacobian_noise(both, control_sizes(problem.robot, U).ravel(), seed)
    return E[:, :n], E[:, n:]


def problem_draws(robot: Robot, seed: int, states: int, N: int) -> list[tuple[QuadraticCost, np.ndarray, np.ndarray]]:
    """The random cost (:func:`~.samples.random_cost`), start ``x0`` (nx,) and plan ``U`` (N, nu) of
    each state of :func:`problem_rows`."""
    draws = []
    for s in range(states):
        rng = generator(seed, "problem", s)
        cost = random_cost(robot, rng)
        draws.append((cost, random_state(robot, rng, 0.3), random_control(robot, rng, (N,))))
    return draws


def problem_rows(
    robot: Robot,
    discs: dict[str, Discretization],
    scheme: str,
    seed: int,
    states: int,
    N: int,
    safety: float,
    costates: bool = True,
    draws: list[tuple[Cost, np.ndarray, np.ndarray]] | None = None,
    label: str = "",
) -> list[DerivativeRow]:
    """``dJ/dU`` (and the costates) of problems of ``N`` steps with a random
    :func:`~.samples.random_cost` on each path of ``discs`` (path -> discretization), at ``states``
    random starts and plans (or the ``(cost, x0, U)`` of ``draws``, their rows named ``label``). The
    paths step alike (the same states to the bit), so the central differences are made once, on the
    first, and compared with each path's adjoint."""
    name = f"{scheme}{', ' + label if label else ''}"
    grads = {p: RowBuilder(f"dJ/dU ({name}{', ' + p if p else ''})", "dJ/dU") for p in discs}
    rhos = {p: RowBuilder(f"costates ({name}{', ' + p if p else ''})", "rho") for p in discs}
    draws = problem_draws(robot, seed, states, N) if draws is None else draws
    for s, (cost, x0, U) in enumerate(draws):
        problems = {p: ControlProblem(robot, cost, N * d.dt, d.dt, discretization=d) for p, d in discs.items()}
        first = next(iter(problems.values()))
        fd = central_difference(
            lambda dz, p=first, x0=x0, U=U: p.cost(x0, U + dz.reshape(U.shape)), control_sizes(robot, U).ravel(), seed=s
        )
        parts = costate_differences(first, first.rollout(x0, U), U, s) if costates else []
        for path, problem in problems.items():
            sol = problem.adjoint(x0, U)
            m = cost_magnitude(robot, sol, U)
            E_grad, E_rho = _adjoint_noise(problem, x0, U, s)
            tol = tolerance(fd, np.array([m]), safety, E_grad)
            grads[path].add(s, sol.gradient.reshape(1, -1), fd, tol, [""], step_names(N, input_names(robot)))
            if costates:
                costate_entry(rhos[path], s, robot, parts, sol, m, safety, E_rho)
    return [r.row() for p in discs for r in ((grads[p], rhos[p]) if costates else (grads[p],))]
