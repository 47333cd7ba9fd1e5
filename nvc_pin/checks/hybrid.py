"""The hybrid quantities of the three-link biped (:mod:`nvc_pin.systems.biped`): steps and gradients
through a touchdown, forward and backward.

* the stance step (no impact inside it): ``F_x``, ``F_u`` of the constrained flow;
* the step that holds a touchdown, the event time located inside it and differentiated with the
  rest (:class:`~nvc_pin.dynamics.hybrid.discretization.HybridDiscretization`): ``F_x``, ``F_u``;
* the same for a backward step (the swing foot landing behind the stance foot while moving
  backward, ``backward_steps=True``);
* ``dJ/dU`` of a problem whose horizon crosses that touchdown.

Each is checked on the pure-Python path and, when ``hybrid_sweeps`` builds, on the compiled one.
The points are drawn around a mid-swing state (forward) and a backward fall, and kept only when
the event lies well inside its step (between :data:`EVENT_WINDOW` of ``dt`` from either end), so
that no difference step moves it into a neighbouring step.

The located event time (``locate_crossing``: a secant to a bracket of 1e-12 s or ``|phi|`` below
1e-13 m) is one more source of noise in the step; the measured noise of :mod:`.fd` (its probe and
the Richardson estimate) covers it: over seeds 0-39 the largest ``err / tol`` of these rows is
0.10, the value of a difference whose error is all truncation.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.hybrid.discretization import HybridDiscretization
from ..model.robot import Robot
from ..ocp.problem import ControlProblem
from .gradients import cost_magnitude, gradient_entry
from .report import DerivativeRow, RowBuilder
from .samples import generator, random_cost
from .steps import StepCheck, sweep_jacobians

#: the event must lie in ``(EVENT_WINDOW dt, (1 - EVENT_WINDOW) dt)`` of its step
EVENT_WINDOW = 0.15
#: draws tried for a point whose event lies in the window
MAX_DRAWS = 40


def _forward_start(rng: np.random.Generator) -> np.ndarray:
    """Mid-swing, the stance toe at the origin, the hip moving forward (paper coordinates
    ``theta_s = 0.1``, ``theta_m = 0.3`` rad, rates 1.0 and 0.5 rad/s, perturbed)."""
    from ..systems.biped import model as biped

    paper = np.array([0.1, 0.3, 0.05, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0])
    paper[:3] += rng.uniform(-0.03, 0.03, 3)
    paper[5:8] += rng.normal(0.0, 0.1, 3)
    return _on_stance_toe(biped.from_paper(paper))


def _backward_start(rng: np.random.Generator) -> np.ndarray:
    """Falling backward: the stance leg leaning back at about -1 rad/s, the swing toe 0.25 m behind
    the stance toe and a little above the ground."""
    x = np.zeros(10)
    x[2] = -0.05 + rng.uniform(-0.01, 0.01)
    x[3] = 0.2 + rng.uniform(-0.02, 0.02)
    x[7] = -1.0 + rng.normal(0.0, 0.1)
    x[8] = rng.normal(0.0, 0.1)
    return _on_stance_toe(x)


def _on_stance_toe(x: np.ndarray) -> np.ndarray:
    """The hip placed (and moving) so that the stance toe sits still at the origin."""
    q1, q1dot = x[2], x[7]
    x[0], x[1] = np.sin(q1), np.cos(q1)
    x[5], x[6] = np.cos(q1) * q1dot, -np.sin(q1) * q1dot
    return x


def touchdown_point(disc: HybridDiscretization, backward: bool, rng: np.random.Generator, steps: int = 60):
    """``(X, U, k)``: a rollout (``steps`` + 1 states, ``steps`` controls) whose first event is at step
    ``k >= 2``, inside :data:`EVENT_WINDOW` of its step; the rollout stops after it.

    Raises:
        RuntimeError: no draw of :data:`MAX_DRAWS` gave such an event (a changed biped).
    """
    dt = disc.dt
    for _ in range(MAX_DRAWS):
        x0 = _backward_start(rng) if backward else _forward_start(rng)
        U = rng.normal(0.0, 1.0, (steps, 2))
        X = disc.rollout(x0, U).copy()
        if disc.events:
            k, s = disc.events[0]
            if k >= 2 and EVENT_WINDOW * dt < s < (1.0 - EVENT_WINDOW) * dt:
                return X[: k + 2], U[: k + 1], k
    raise RuntimeError(f"no {'backward' if backward else 'forward'} touchdown inside a step in {MAX_DRAWS} draws")


def _step_rows(robot: Robot, discs: dict, points, what: str, safety: float) -> list[DerivativeRow]:
    """``F_x``, ``F_u`` of the steps at ``points`` on each path of ``discs`` (name -> discretization)."""
    rows = []
    for path, disc in discs.items():
        check = StepCheck(robot, disc, points, safety)
        jac = disc.step_jacobians if path == "python" else sweep_jacobians(disc)
        rows += check.rows(f"hybrid {what}", f"({path})", jac)
    return rows


def _gradient_row(
    robot: Robot, disc: HybridDiscretization, draws, label: str, seed: int, N: int, safety: float
) -> DerivativeRow:
    """``dJ/dU`` of problems of ``N`` steps from ``X[k - 2]`` of each draw ``(X, U, k)`` (the touchdown
    at the third step), each with a random cost."""
    row = RowBuilder(f"hybrid dJ/dU {label}", "dJ/dU")
    for state, (X, U, k) in enumerate(draws):
        x0, V = X[k - 2], np.zeros((N, 2))
        V[:3] = U[k - 2 : k + 1]
        cost = random_cost(robot, generator(seed, "hybrid cost", state))
        problem = ControlProblem(robot, cost, N * disc.dt, disc.dt, discretization=disc)
        sol = problem.adjoint(x0, V)
        gradient_entry(row, state, robot, lambda W, p=problem, x0=x0: p.cost(x0, W), V, sol, cost_magnitude(robot, sol, V),
                       safety, gradient_at=lambda W, p=problem, x0=x0: p.adjoint(x0, W).gradient)  # fmt: skip
    return row.row()


def hybrid_rows(
    robot: Robot, seed: int, states: int, N: int, dt: float, safety: float, backend: str = "auto"
) -> tuple[list[DerivativeRow], list[str]]:
    """Every hybrid row of the biped ``robot`` (see the module) and the paths not checked, with why;
    ``backend`` as :func:`~nvc_pin.checks.check.check_derivatives`' (``"compiled"`` raises
    :class:`~nvc_pin.exceptions.NativeUnavailable` without the compiled hybrid sweeps)."""
    from ..systems.biped import model as biped

    rows, skipped = [], []
    for backward in (False, True):
        discs = {"python": biped.make_hybrid_discretization(robot, dt, backend="python", backward=backward)}
        compiled = biped.make_hybrid_discretization(robot, dt, backend=backend, backward=backward)
        if compiled.uses_native:
            discs["compiled"] = compiled
        elif not backward:
            skipped.append("the compiled hybrid sweeps (hybrid_sweeps): " + _native_reason(backend))
        rng = generator(seed, f"hybrid {backward}", 0)
        draws = [touchdown_point(discs["python"], backward, rng) for _ in range(states)]
        kind = "backward " if backward else ""
        if not backward:
            rows += _step_rows(robot, discs, [(X[0], U[0]) for X, U, _ in draws], "stance", safety)
        rows += _step_rows(robot, discs, [(X[k], U[k]) for X, U, k in draws], f"{kind}impact", safety)
        for path, disc in discs.items():
            rows.append(_gradient_row(robot, disc, draws, f"({kind}touchdown, {path})", seed, max(N, 3), safety))
    return rows, skipped


def _native_reason(backend: str) -> str:
    if backend == "python":
        return "not asked (backend='python')"
    from ..backends import native as native_module

    return str(native_module.status("hybrid_sweeps").get("reason", "not built"))
