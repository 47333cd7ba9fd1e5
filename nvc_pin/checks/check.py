"""``check_derivatives``: every derivative nvc_pin computes for a robot, against central finite
differences on the manifold, with tolerances from the differences' own error floor (:mod:`.fd`).

The quantities (one row each, :mod:`.report`), on every path that applies:

* ABA: ``da/dq``, ``da/dv``, ``da/du`` (:mod:`.steps`);
* semi-implicit Euler's ``F_x``, ``F_u``: the per-step reference and one step of the horizon
  sweep on the pure-Python, the compiled and the generated-step path; RK4's ``F_x``, ``F_u``;
* ``dJ/dU`` and the costates ``rho`` of a :class:`~nvc_pin.ocp.problem.ControlProblem` with random
  weights, on each Euler path and on RK4 (:mod:`.gradients`);
* on flat robots, ``dJ/dU`` and the costates through the tool frame's pose on SE(3) against random
  targets (:mod:`.frame`), and ``dJ/dV`` of the pre-stabilised rollout with its gains active and some inputs
  clipped, Python and compiled (:mod:`.feedback`);
* on the biped, the stance step, the step through a touchdown, a backward-step touchdown and the
  gradient over a horizon through each (:mod:`.hybrid`);
* on the quadrupeds of :data:`~nvc_pin.systems.legged.robots.QUADRUPED_FEET` (by name, floating
  base), the contact dynamics, the touchdown impulse, the scheduled step through a touchdown, and
  the gradients of a trot horizon through it, open loop and pre-stabilised (:mod:`.legged`).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from ..backends.choice import check_backend
from ..dynamics.discretization_base import Discretization
from ..dynamics.euler import SemiImplicitEuler
from ..dynamics.rk4 import RK4
from ..exceptions import InvalidParameter, NativeUnavailable
from ..model.robot import Robot
from ..ocp.problem import ControlProblem
from ..validation import check_count, positive_float
from .fd import SAFETY
from .feedback import feedback_gradient_row, feedback_starts
from .gradients import problem_draws, problem_rows
from .report import DerivativeReport, DerivativeRow
from .robots import Target, load_target
from .samples import check_step, generator, input_inertia, random_control, random_cost
from .steps import StepCheck, aba_rows, random_points, sweep_jacobians

#: bounds that keep a check to seconds
MAX_STATES = 50
MAX_HORIZON = 50
#: the feedback rollout's limits: +- this many times the inertia each input drives [N or N m]
#: (the random plans are about 2 of them: some inputs clip)
FEEDBACK_LIMIT = 3.0
#: the quadrupeds' groups of rows (:mod:`.legged`)
LEGGED_GROUPS = ("contact", "impulse", "legged-step", "legged-gradient", "legged-feedback")
#: the groups of rows ``only`` can select
GROUPS = ("aba", "steps", "gradients", "frame", "feedback", "hybrid", *LEGGED_GROUPS)


def check_derivatives(
    robot: Robot | str,
    *,
    floating_base: bool | None = None,
    seed: int = 0,
    states: int = 3,
    horizon: int = 4,
    dt: float = 0.01,
    generated: bool = True,
    backend: str = "auto",
    hybrid: bool | None = None,
    legged: bool | None = None,
    only: Iterable[str] | None = None,
    safety: float = SAFETY,
) -> DerivativeReport:
    """Check nvc_pin's derivatives of ``robot`` against central finite differences (see the module).

    Args:
        robot: a :class:`~nvc_pin.model.robot.Robot`, a URDF file, or a name: ``cartpole``,
            ``biped``, or an example-robot-data robot (``ur5``, ``solo12``, ``talos``, ...).
        floating_base: add a free flyer to a URDF or name (``None``: example-robot-data's choice for
            its names, a fixed base otherwise).
        seed: the seed of every random state, control and weight (an integer >= 0).
        states: random states (trajectories) per quantity, 1 to :data:`MAX_STATES`.
        horizon: steps ``N`` of the gradient checks (each takes ``4 N nu`` cost evaluations), 1 to
            :data:`MAX_HORIZON`.
        dt: the step [s]; a smaller one when the model's fastest mode needs it (the report's
            ``notes`` say so, :func:`~.samples.check_step`).
        generated: also check the generated step (flat models with ``nv <= 12``; its first use per
            model compiles it, seconds, cached).
        backend: ``"auto"``: the compiled paths too where they built (else ``skipped`` says why);
            ``"python"``: the pure-Python paths only; ``"compiled"``: the compiled paths too, or raise.
        hybrid: the biped's hybrid rows: ``None`` for the biped only, ``False`` never.
        legged: the quadrupeds' rows (:mod:`.legged`): ``None`` for their names, ``False`` never.
        only: the groups of rows to check, of :data:`GROUPS` (``aba``; ``steps``: ``F_x``, ``F_u``;
            ``gradients``: ``dJ/dU``, costates; ``frame``: the same through a frame pose; ``feedback``; ``hybrid``; :data:`LEGGED_GROUPS`); default all.
        safety: the factor on the error floor (:data:`~.fd.SAFETY`).

    Returns:
        A :class:`~nvc_pin.checks.report.DerivativeReport`: ``.passed``, ``.rows``, ``.failures()``, ``.format()``.

    Raises:
        RobotNotFound: an unknown name (the message lists the valid ones).
        InvalidParameter: a bad seed, count, step or option (the message says what is valid).
        NativeUnavailable: ``backend="compiled"`` without a compiled module that a path needs.
        URDFError: a URDF that cannot be loaded.
    """
    t0 = time.perf_counter()
    seed, states, horizon, dt, safety = _settings(seed, states, horizon, dt, safety, backend)
    groups = _groups(only)
    target = load_target(robot, floating_base)
    bot = target.robot
    quadruped = _special_targets(target, robot, floating_base, hybrid, legged)
    dt, note = check_step(bot, dt, _points(bot, seed, states, horizon))
    groups = groups if target.hybrid and hybrid is not False else groups - {"hybrid"}
    rows, skipped = _Run(bot, seed, states, horizon, dt, safety).rows(groups, backend, generated)
    more, why, notes = _legged_rows(quadruped, legged, groups, only is not None, seed, states, safety)
    return DerivativeReport(bot.name, bot.nv, bot.nu, _has_free_flyer(bot), seed, states, horizon, dt,
                            tuple(rows + more), tuple(skipped + why), time.perf_counter() - t0,
                            tuple(([note] if note else []) + notes))  # fmt: skip


def _special_targets(target: Target, robot: Robot | str, floating_base: bool | None, hybrid: bool | None,
                     legged: bool | None) -> str | None:  # fmt: skip
    """The name of the quadruped ``robot`` names (loaded with its floating base), else ``None``.

    Raises:
        InvalidParameter: ``hybrid`` or ``legged`` asks for the rows of another robot.
    """
    from ..systems.legged.robots import QUADRUPED_FEET

    name = target.robot.name
    if hybrid and not target.hybrid:
        raise InvalidParameter("hybrid", hybrid, f"None or False for robot {name!r} (the hybrid rows are the "
                               "biped's: check_derivatives('biped'))")  # fmt: skip
    named = isinstance(robot, str) and robot in QUADRUPED_FEET and floating_base is not False
    if legged and not named:
        raise InvalidParameter("legged", legged, f"None or False for robot {name!r} (the legged rows are the "
                               f"quadrupeds', by name with their floating base: {', '.join(QUADRUPED_FEET)})")  # fmt: skip
    return str(robot) if named else None


def _legged_rows(
    quadruped: str | None, legged: bool | None, groups: set[str], asked: bool, seed: int, states: int, safety: float
) -> tuple[list[DerivativeRow], list[str], list[str]]:
    """The legged groups' rows of ``quadruped`` (:mod:`.legged`), the rows not checked (with why,
    when ``asked`` for by ``only``) and notes."""
    if not groups & set(LEGGED_GROUPS):
        return [], [], []
    if quadruped is None or legged is False:
        why = "not asked (legged=False)" if legged is False else "not a quadruped of QUADRUPED_FEET by name"
        return [], [f"the legged rows: {why}"] if asked else [], []
    from .legged import legged_rows

    rows, notes = legged_rows(quadruped, groups, seed, states, safety)
    return rows, [], notes


class _Run(NamedTuple):
    """One check's robot and settings; :meth:`rows` runs the groups."""

    robot: Robot
    seed: int
    states: int
    horizon: int
    dt: float
    safety: float

    def rows(self, groups: set[str], backend: str, generated: bool) -> tuple[list[DerivativeRow], list[str]]:
        """The rows of ``groups`` but the legged ones, and the paths not checked, with why."""
        bot, seed, states, horizon, dt, safety = self
        discs, skipped = _euler_paths(bot, dt, backend, generated) if groups & {"steps", "gradients", "frame",
                                                                                "feedback"} \
            else ({}, [])  # fmt: skip
        rows = aba_rows(bot, seed, states, safety) if "aba" in groups else []
        if "steps" in groups:
            rows += _step_rows(bot, discs, dt, seed, states, safety)
        if "gradients" in groups:
            rows += _gradient_rows(bot, discs, dt, seed, states, horizon, safety)
        if "frame" in groups and bot.is_flat:
            from .frame import frame_rows

            rows += frame_rows(bot, discs, seed, states, horizon, safety)
        if "feedback" in groups:
            rows += _feedback_rows(bot, discs, seed, states, horizon, safety, skipped, backend)
        if "hybrid" in groups:
            from .hybrid import hybrid_rows

            more, why = hybrid_rows(bot, seed, states, horizon, dt, safety, backend)
            rows, skipped = rows + more, skipped + why
        return rows, skipped


def _points(robot: Robot, seed: int, states: int, horizon: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Every ``(x, u)`` the quantities start from (the step must resolve the fastest mode at each)."""
    points = [p for key in ("aba", "euler", "rk4") for p in random_points(robot, key, seed, states)]
    points += [(x0, U[0]) for _, x0, U in problem_draws(robot, seed, states, horizon)]
    return points + [(x, random_control(robot, generator(seed, "omega", s)))
                     for s, x in enumerate(feedback_starts(robot, seed, states))]  # fmt: skip


def _groups(only: Iterable[str] | None) -> set[str]:
    """The groups of rows to run (:data:`GROUPS`)."""
    if only is None:
        return set(GROUPS)
    chosen = [only] if isinstance(only, str) else list(only)
    for g in chosen:
        if g not in GROUPS:
            raise InvalidParameter("only", g, f"a list of {', '.join(GROUPS)}")
    return set(chosen)


def _gradient_rows(
    robot: Robot, discs: dict[str, Discretization], dt: float, seed: int, states: int, horizon: int, safety: float
) -> list[DerivativeRow]:
    """``dJ/dU`` and the costates on each Euler path (the ones that step alike share their
    differences), and ``dJ/dU`` on RK4."""
    alike = {p: d for p, d in discs.items() if p != "generated"}
    rows = problem_rows(robot, alike, "euler", seed, states, horizon, safety)
    if "generated" in discs:
        rows += problem_rows(robot, {"generated": discs["generated"]}, "euler", seed, states, horizon, safety)
    return rows + problem_rows(robot, {"": RK4(robot, dt)}, "rk4", seed, states, horizon, safety, costates=False)


def _settings(seed, states, horizon, dt, safety, backend) -> tuple[int, int, int, float, float]:
    """The validated settings (typed errors with what was given and what is valid)."""
    check_backend(backend, "check_derivatives")
    for name, value, least in (("seed", seed, 0), ("states", states, 1), ("horizon", horizon, 1)):
        if isinstance(value, bool):  # check_count would take True for 1
            raise InvalidParameter(name, value, f"an integer >= {least}")
    seed = check_count("seed", seed, 0)
    states = check_count("states", states, 1)
    horizon = check_count("horizon", horizon, 1)
    if states > MAX_STATES:
        raise InvalidParameter("states", states, f"an integer from 1 to {MAX_STATES}")
    if horizon > MAX_HORIZON:
        raise InvalidParameter("horizon", horizon, f"an integer from 1 to {MAX_HORIZON}")
    return seed, states, horizon, positive_float(dt, "dt"), positive_float(safety, "safety")


def _has_free_flyer(robot: Robot) -> bool:
    return any(j.shortname() == "JointModelFreeFlyer" for j in list(robot.model.joints)[1:])


def _euler_paths(robot: Robot, dt: float, backend: str, generated: bool) -> tuple[dict[str, Discretization], list[str]]:
    """The semi-implicit Euler discretization of each path that applies (``python``, ``compiled``,
    ``generated``) and the paths not checked, with why."""
    discs: dict[str, Discretization] = {"python": SemiImplicitEuler(robot, dt, backend="python")}
    skipped = []
    if backend == "python":
        return discs, ["the compiled and generated paths: not asked (backend='python')"]
    compiled = SemiImplicitEuler(robot, dt, backend=backend)
    if compiled.uses_native:
        discs["compiled"] = compiled
    else:
        from ..backends import native as native_module

        skipped.append(f"the compiled Euler sweeps: {native_module.status('euler_sweeps')['reason']}")
    if not generated:
        skipped.append("the generated step: not asked (generated=False)")
    elif compiled.uses_native:
        try:
            discs["generated"] = SemiImplicitEuler(robot, dt, backend=backend, generated=True)
        except NativeUnavailable as exc:
            skipped.append(f"the generated step: {exc}")
    return discs, skipped


def _step_rows(
    robot: Robot, discs: dict[str, Discretization], dt: float, seed: int, states: int, safety: float
) -> list[DerivativeRow]:
    """Euler's ``F_x``, ``F_u`` on every path (the reference and each sweep) and RK4's."""
    points = random_points(robot, "euler", seed, states)
    python = discs["python"]
    shared = StepCheck(robot, python, points, safety)  # the Python and compiled paths step with pin.aba alike
    rows = shared.rows("euler", "(reference)", python.step_jacobians)
    for path, disc in discs.items():
        check = StepCheck(robot, disc, points, safety) if path == "generated" else shared
        rows += check.rows("euler", f"({path})", sweep_jacobians(disc))
    rk4 = RK4(robot, dt)
    rows += StepCheck(robot, rk4, random_points(robot, "rk4", seed, states), safety).rows("rk4", "", rk4.step_jacobians)
    return rows


def _feedback_rows(
    robot: Robot,
    discs: dict[str, Discretization],
    seed: int,
    states: int,
    horizon: int,
    safety: float,
    skipped: list[str],
    backend: str = "auto",
) -> list[DerivativeRow]:
    """``dJ/dV`` of the pre-stabilised rollout, Python and compiled (flat robots; the compiled row's
    rollout takes ``backend``)."""
    if not robot.is_flat:
        skipped.append("the pre-stabilised rollout's gradient on a random cost: the free flyer's is checked on "
                       "a quadruped's legged cost (legged-feedback), not on an arbitrary one")
        return []
    limit = FEEDBACK_LIMIT * input_inertia(robot)
    rows = []
    for path, rollout_backend in (("python", "python"), ("compiled", backend)):
        disc = discs["python"] if path == "python" else discs.get("generated", discs.get("compiled"))
        if disc is None:
            continue
        label = "(compiled, generated step)" if disc is discs.get("generated") else f"({path})"
        cost = random_cost(robot, generator(seed, "feedback cost", 0))
        problem = ControlProblem(robot, cost, horizon * disc.dt, disc.dt, discretization=disc)
        rows.append(
            feedback_gradient_row(
                problem, -limit, limit, backend=rollout_backend, label=label, seed=seed, states=states, safety=safety
            )
        )
    return rows
