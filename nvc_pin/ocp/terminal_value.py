"""A stabilising terminal value: the discrete LQR cost-to-go at the goal as the terminal weight ``P``.

A finite horizon ``T`` sees only part of the future; on an unstable equilibrium (the upright
cart-pole) a plan that ends near the goal but moving away from it looks cheap. With
``m(x_N) = 1/2 e_N^T P e_N`` and ``P`` the stabilising solution of the discrete algebraic Riccati
equation of the step linearised at the goal,

.. math::
    P = dt\\,Q + A^T P A - A^T P B (dt\\,R + B^T P B)^{-1} B^T P A,\\qquad A = F_x, B = F_u,

the terminal cost is the infinite-horizon cost of the LQR that would take over at ``T``: the
horizon's cost then approximates the whole future, and short horizons suffice.

The solution is checked, not trusted: SciPy's solver returns a non-stabilising ``P`` without a
word when a mode on the unit circle is invisible to ``Q`` (the cart-pole with no weight on the
cart's position: closed-loop spectral radius 1.0), and fails with a bare ``LinAlgError`` or
``ValueError`` when a mode cannot be moved by the inputs (zero actuation; the cart-pole driven at
the hinge, whose horizontal momentum no input changes). Both are a
:class:`~nvc_pin.exceptions.NoStabilisingSolution` that names the mode.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.linalg import eig, solve_discrete_are, solve_discrete_lyapunov

from ..dynamics.discretization_base import Discretization
from ..exceptions import NoStabilisingSolution
from ..model.robot import Robot
from ..validation import as_positive_definite, as_weight_matrix

#: The closed loop ``A - B K`` counts as stable when its spectral radius is below ``1 - STABILITY_MARGIN``
#: (``sqrt(eps)``: the accuracy of an eigenvalue in a Jordan block of the undamped joints' ``A``).
STABILITY_MARGIN = float(np.sqrt(np.finfo(float).eps))
#: Modes with ``|lambda| >= 1 - MARGINAL`` are the ones a stabilising solution must control and see.
MARGINAL = 1e-6
#: SciPy's answer is refined by Newton corrections when its Riccati residual, relative to ``max |P|``,
#: is above this (measured: 9.9e-15 on the cart-pole, Euler, and 2.6e-12 on the double pendulum driven
#: at its second joint, upright, where two corrections bring it to 1.3e-15).
REFINE_ABOVE = 1e-13
#: At most this many Newton corrections; the one with the smallest residual is kept.
NEWTON_STEPS = 3


def lqr_terminal_weight(
    discretization: Discretization,
    x_goal: npt.ArrayLike,
    Q: npt.ArrayLike,
    R: npt.ArrayLike,
    *,
    u_goal: npt.ArrayLike | None = None,
) -> np.ndarray:
    """``P`` (2nv, 2nv), symmetric positive semi-definite: the stabilising solution of the discrete
    LQR at ``(x_goal, u_goal)`` for the running weights ``Q`` [cost/(unit^2 s)] and ``R``
    [cost/(unit u^2 s)] (both multiplied by the step ``dt`` [s]).

    Raises:
        NoStabilisingSolution: a mode of the step at the goal on or outside the unit circle that
            the inputs cannot move (zero actuation, a conserved momentum) or that ``Q`` does not
            weigh; the message names the mode by joint. A subclass of ``InvalidParameter``.
        InvalidWeights, ShapeError: ``Q`` or ``R`` not valid weights.
    """
    robot = discretization.robot
    xg = robot.validate_state(x_goal, "x_goal")
    ug = np.zeros(robot.nu) if u_goal is None else np.asarray(u_goal, dtype=float).reshape(robot.nu)
    Qm = as_weight_matrix(Q, robot.ndx, "Q")
    Rm = as_positive_definite(R, robot.nu, "R")
    _, A, B = discretization.step_jacobians(xg, ug)
    dt = discretization.dt
    return stabilising_dare(A, B, dt * Qm, dt * Rm, tangent_labels(robot))


def stabilising_dare(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, labels: list[str] | None = None
) -> np.ndarray:
    """The stabilising solution ``P`` (n, n) of ``P = Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A``,
    symmetrised, with the closed loop ``A - B K`` (``K = (R + B^T P B)^-1 B^T P A``) of spectral
    radius below ``1 - STABILITY_MARGIN``.

    Args:
        A, B: the step's Jacobians (n, n), (n, nu); Q (n, n) PSD and R (nu, nu) PD: the weights of one step.
        labels: a name per state coordinate (n,), for the error message.

    Raises:
        NoStabilisingSolution: no such ``P`` (see :func:`lqr_terminal_weight`).
    """
    labels = labels or [f"x[{i}]" for i in range(A.shape[0])]
    try:
        P = solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        raise _diagnose(A, B, Q, labels, None) from None
    P = refine(A, B, Q, R, 0.5 * (P + P.T))
    radius = closed_loop_radius(A, B, R, P)
    if not (np.all(np.isfinite(P)) and radius < 1.0 - STABILITY_MARGIN):
        raise _diagnose(A, B, Q, labels, radius)
    return P


def riccati_residual(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A - P`` (n, n): zero at a solution."""
    BPA = B.T @ P @ A
    return Q + A.T @ P @ A - BPA.T @ np.linalg.solve(R + B.T @ P @ B, BPA) - P


def refine(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``P`` itself when its residual is at most :data:`REFINE_ABOVE` of ``max |P|``, else the best of up
    to :data:`NEWTON_STEPS` Newton corrections ``P + X``, ``X = A_K^T X A_K + residual(P)``, ``A_K = A - B K``."""
    if not np.all(np.isfinite(P)):
        return P
    scale = np.abs(P).max() or 1.0
    best, size = P, np.abs(riccati_residual(A, B, Q, R, P)).max() / scale
    if size <= REFINE_ABOVE:
        return P
    for _ in range(NEWTON_STEPS):
        A_K = A - B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        try:
            X = solve_discrete_lyapunov(A_K.T, riccati_residual(A, B, Q, R, P))
        except (np.linalg.LinAlgError, ValueError):
            break
        P = P + 0.5 * (X + X.T)
        r = np.abs(riccati_residual(A, B, Q, R, P)).max() / scale
        if not r < size:
            break
        best, size = P, r
    return best


def closed_loop_radius(A: np.ndarray, B: np.ndarray, R: np.ndarray, P: np.ndarray) -> float:
    """Spectral radius of ``A - B K``, ``K = (R + B^T P B)^-1 B^T P A`` (NaN for a non-finite ``P``)."""
    if not np.all(np.isfinite(P)):
        return float("nan")
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return float(np.abs(np.linalg.eigvals(A - B @ K)).max())


def tangent_labels(robot: Robot) -> list[str]:
    """A name per tangent coordinate (2nv,): ``"<joint> position"`` then ``"<joint> velocity"``
    (``"<joint>[k]"`` for a joint with several degrees of freedom)."""
    names = [""] * robot.nv
    for name, joint in zip(robot.joint_names, list(robot.model.joints)[1:]):
        for k in range(joint.nv):
            names[joint.idx_v + k] = name if joint.nv == 1 else f"{name}[{k}]"
    return [f"{n} position" for n in names] + [f"{n} velocity" for n in names]


def _diagnose(A, B, Q, labels, radius) -> NoStabilisingSolution:
    """The error for a DARE without a stabilising solution: the marginal or unstable mode of ``A``
    that the inputs move least (its left eigenvector ``w``: ``|B^T w|`` relative to ``|B| |w|``) or
    that ``Q`` weighs least (its right eigenvector ``v``: ``v^H Q v`` relative to ``|Q| |v|^2``)."""
    lam, W, V = eig(A, left=True, right=True)
    bad = np.flatnonzero(np.abs(lam) >= 1.0 - MARGINAL)
    got = "" if radius is None else f"; the solver's answer leaves a closed loop of spectral radius {radius:.6g}"
    if bad.size == 0:
        return NoStabilisingSolution(
            None,
            "solver",
            "",
            radius,
            "the Riccati solver found no stabilising solution" + got,
            "a better conditioned problem (weights of similar scale, another step)",
        )
    nB, nQ = np.linalg.norm(B, 2), np.linalg.norm(Q, 2)
    moved = [np.linalg.norm(B.T @ W[:, i].conj()) / nB / np.linalg.norm(W[:, i]) if nB > 0 else 0.0 for i in bad]
    seen = [np.sqrt(abs(V[:, i].conj() @ Q @ V[:, i]) / nQ) / np.linalg.norm(V[:, i]) if nQ > 0 else 0.0 for i in bad]
    i, j = int(np.argmin(moved)), int(np.argmin(seen))
    if moved[i] <= seen[j]:
        lam_i, mode = complex(lam[bad[i]]), combination(W[:, bad[i]], labels)
        return NoStabilisingSolution(
            lam_i,
            "inputs",
            mode,
            radius,
            f"the inputs cannot change ({mode}){_eigenvalue(lam_i)}{got}",
            "actuation that moves every mode on or outside the unit circle (stabilisable): "
            "another actuated joint, or another goal",
        )
    lam_j, mode = complex(lam[bad[j]]), combination(V[:, bad[j]], labels)
    return NoStabilisingSolution(
        lam_j,
        "weights",
        mode,
        radius,
        f"Q gives no weight to the motion along ({mode}){_eigenvalue(lam_j)}{got}",
        "a Q that weighs every mode on or outside the unit circle (detectable): a positive weight on it",
    )


def _eigenvalue(z: complex) -> str:
    """``", eigenvalue 1 of the step at the goal (|.| = 1)"``."""
    text = f"{z.real:.6g}" if z.imag == 0 else f"{z:.6g}"
    return f", eigenvalue {text} of the step at the goal (|.| = {abs(z):.6g})"


def combination(vector: np.ndarray, labels: list[str], share: float = 0.1) -> str:
    """``"0.97 slider velocity + 0.24 hinge velocity"``: the entries of a (complex) vector of at least
    ``share`` of its largest, scaled to unit norm, its largest entry made real and positive."""
    v = np.asarray(vector, dtype=complex)
    v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))])) / np.linalg.norm(v)
    big = np.abs(v) >= share * np.abs(v).max()
    terms = [f"{v[k].real:+.2f} {labels[k]}" for k in np.flatnonzero(big)]
    return " ".join(terms).lstrip("+").replace(" +", " + ").replace(" -", " - ")
