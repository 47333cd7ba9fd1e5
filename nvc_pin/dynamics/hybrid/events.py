"""Locating the touchdown time inside a step (not snapped to the grid).

Find ``s`` in ``(0, h]`` with ``phi(Phi(x, u, s)) = 0`` given ``phi(x) > 0 >= phi(Phi(x, u, h))``.
A safeguarded secant (Illinois / regula falsi) keeps the root bracketed and converges
superlinearly; it stops when the bracket is shorter than ``tol`` [s] or ``|phi|`` is below
``phi_tol`` [m]. The step Jacobian (:mod:`.discretization`) assumes ``phi = 0`` at the
located time, so the default tolerances are far below the 1e-6 s the problem needs.
"""

from __future__ import annotations

from collections.abc import Callable


def locate_crossing(
    g: Callable[[float], float],
    h: float,
    g0: float,
    gh: float,
    tol: float = 1e-12,
    phi_tol: float = 1e-13,
    max_iter: int = 60,
) -> float:
    """Time ``s`` [s] in ``(0, h]`` where the scalar ``g`` (``g(0) = g0 > 0``, ``g(h) = gh <= 0``) crosses 0."""
    if gh == 0.0:
        return h
    a, b, ga, gb = 0.0, h, g0, gh
    side = 0
    s = b
    for _ in range(max_iter):
        s = (a * gb - b * ga) / (gb - ga)
        if not (a < s < b):
            s = 0.5 * (a + b)
        gs = g(s)
        if abs(gs) <= phi_tol or b - a <= tol:
            return s
        if gs > 0.0:
            a, ga = s, gs
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            b, gb = s, gs
            if side == -1:
                ga *= 0.5
            side = -1
    return s
