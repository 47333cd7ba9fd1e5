"""The gradient of the pre-stabilised rollout (:mod:`nvc_pin.control.feedback_rollout`), flat robots.

``u_k = sat(v_k + K_k (x_k (-) xbar_k))``, ``x_{k+1} = F(x_k, u_k)``: ``dJ/dV`` (N, nu) [cost / unit u]
of :meth:`FeedbackRollout.adjoint <nvc_pin.control.feedback_rollout.FeedbackRollout.adjoint>` against
central differences of :meth:`FeedbackRollout.cost <nvc_pin.control.feedback_rollout.FeedbackRollout.cost>`.

Each random point is set up so that every branch of that gradient runs: a nominal ``(xbar, ubar)``
and Riccati gains along it (:meth:`~nvc_pin.control.feedback_rollout.FeedbackRollout.update`), a start
off the nominal (the feedback acts), and a plan near the nominal's controls with some inputs beyond
the limits (``sat`` clips them; the first input at the first step always, when its upper limit
is finite). No input's pre-saturation value is within
:data:`KINK_MARGIN` of a limit (a plan entry that lands there is moved away), so no difference
step straddles the kink of ``sat``.
"""

from __future__ import annotations

import numpy as np

from ..control.feedback_rollout import FeedbackRollout
from ..model.manifold import StateManifold
from ..ocp.problem import ControlProblem
from .fd import SAFETY
from .gradients import cost_magnitude, gradient_entry
from .report import DerivativeRow, RowBuilder
from .samples import generator, input_inertia, random_state

#: the smallest distance of a pre-saturation input from a limit, relative to the input's half box:
#: about 100 times the largest difference step (2 :data:`~.fd.STEP` of a plan entry's size)
KINK_MARGIN = 2e-3
#: draws of a point whose closed-loop rollout stays finite
MAX_DRAWS = 10


def _half_widths(lo: np.ndarray, hi: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half width of each input's box (``scale`` where a limit is infinite)."""
    finite = np.isfinite(lo) & np.isfinite(hi)
    centre = np.where(finite, 0.5 * (lo + hi), 0.0)
    half = np.where(finite, 0.5 * (hi - lo), scale)
    return centre, np.maximum(half, 1e-12)


def _pre_saturation(fb: FeedbackRollout, manifold: StateManifold, X: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``v_k + K_k (x_k (-) xbar_k)`` (N, nu) along the closed-loop states ``X``."""
    E = np.array([manifold.difference(fb.Xbar[k], X[k]) for k in range(V.shape[0])])
    return V + np.einsum("kij,kj->ki", fb.K, E)


def away_from_kinks(
    fb: FeedbackRollout, manifold: StateManifold, x0: np.ndarray, V: np.ndarray, scale: np.ndarray
) -> np.ndarray:
    """``V`` with entries moved until no pre-saturation input is within :data:`KINK_MARGIN` ``scale``
    of a limit (``scale`` (nu,): each input's size [N or N m])."""
    lo, hi = fb.u_min, fb.u_max
    margin = KINK_MARGIN * scale
    for _ in range(4 * V.size):
        X, _, _ = fb.rollout(x0, V)
        raw = _pre_saturation(fb, manifold, X, V)
        near = np.argwhere((np.abs(raw - lo) < margin) | (np.abs(raw - hi) < margin))
        if near.size == 0:
            return V
        k, i = near[0]
        limit = lo[i] if abs(raw[k, i] - lo[i]) < margin[i] else hi[i]
        V[k, i] += 3.0 * margin[i] * (1.0 if raw[k, i] >= limit else -1.0)  # raw_k moves with v_k one to one
    raise RuntimeError("no plan keeps every input of the pre-stabilised rollout away from its limits")


def feedback_starts(robot, seed: int, states: int) -> list[np.ndarray]:
    """The nominal's start of each state of :func:`feedback_gradient_row` (its first draw)."""
    return [random_state(robot, generator(seed, "feedback", s), 0.3) for s in range(states)]


def primed_point(fb: FeedbackRollout, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(x1, V)``: set ``fb``'s nominal and gains from a random plan, then a start off that nominal
    and a plan with some inputs clipped (see the module); a draw whose closed-loop cost is not
    finite is drawn again (up to :data:`MAX_DRAWS` times; the last one is returned)."""
    for _ in range(MAX_DRAWS):
        x1, V = _draw(fb, rng)
        if np.isfinite(fb.cost(x1, V).J):
            break
    return x1, V


def _draw(fb: FeedbackRollout, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One draw of :func:`primed_point`."""
    problem, robot = fb.problem, fb.problem.robot
    manifold = StateManifold(robot)
    N, nu = problem.N, robot.nu
    centre, half = _half_widths(fb.u_min, fb.u_max, 2.0 * input_inertia(robot))
    x0 = random_state(robot, rng, 0.3)
    fb.reset()
    X, U, _ = fb.rollout(x0, centre + half * rng.uniform(-0.8, 0.8, (N, nu)))
    fb.update(X, U)
    x1 = manifold.integrate(x0, 0.05 * rng.normal(size=robot.ndx))
    V = U + 0.3 * half * rng.normal(size=(N, nu))
    # the first input beyond its upper limit by half its box, whatever the feedback adds: clipped
    feedback = abs(float(fb.K[0, 0] @ manifold.difference(fb.Xbar[0], x1)))
    V[0, 0] = centre[0] + 1.5 * half[0] + feedback
    return x1, away_from_kinks(fb, manifold, x1, V, half)


def feedback_gradient_row(
    problem: ControlProblem,
    u_min: np.ndarray,
    u_max: np.ndarray,
    *,
    backend: str,
    label: str,
    seed: int = 0,
    states: int = 3,
    weight: float | np.ndarray | None = None,
    safety: float = SAFETY,
) -> DerivativeRow:
    """The row of ``dJ/dV`` of the pre-stabilised rollout on ``problem`` (see the module).

    Args:
        problem: a problem of a flat robot with a quadratic cost model (``Q``, ``P``); its
            discretization is the step under test.
        u_min, u_max: the limits of ``sat`` (nu,); finite limits make some inputs clip.
        backend: the rollout's (:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`):
            ``"auto"`` the compiled rollout, Riccati pass and costates where they built, ``"python"``
            the Python reference, ``"compiled"`` the compiled ones or
            :class:`~nvc_pin.exceptions.NativeUnavailable`.
        label: the path's name in the row; seed, states: the random points.
        weight: the gains' control weight (default ``1 / diag(B^T M B)^2``: a unit acceleration costs 1).
    """
    robot = problem.robot
    w = 1.0 / input_inertia(robot) ** 2 if weight is None else weight
    fb = FeedbackRollout(
        problem, np.asarray(u_min, dtype=float), np.asarray(u_max, dtype=float), weight=w, backend=backend
    )
    row = RowBuilder(f"feedback dJ/dV {label}", "dJ/dV")
    for s in range(states):
        x1, V = primed_point(fb, generator(seed, "feedback", s))
        sol, _ = fb.adjoint(x1, V)
        m = cost_magnitude(robot, sol, V)
        gradient_entry(row, s, robot, lambda W, x1=x1: fb.cost(x1, W).J, V, sol, m, safety,
                       gradient_at=lambda W, x1=x1: fb.adjoint(x1, W)[0].gradient)  # fmt: skip
    return row.row()
