"""Saturations that keep a descent direction (Proposition 2, Fig. 2).

Each maps the default control ``v`` (N, nu), a direction ``w`` (N, nu) and a step
``s > 0`` to a control inside ``[u_min, u_max]``. Every one is ``u = v + Gamma(t) w`` with
a non-negative diagonal ``Gamma(t)``, so the first-order change of ``J`` stays negative.

* ``clip``: ``u = clip(v + s w)`` (the paper's simulations).
* ``stretch``: every nonzero component goes to ``s`` times the way to the limit it points
  at (``s = 1``: bang-bang); unbounded components fall back to clipping.
* ``scale``: ``v + c(t) s w`` with one factor ``c(t) <= 1`` per step so the whole vector
  ``w(t)`` keeps its direction and just fits in the box.
"""

from __future__ import annotations

import numpy as np


def clip(v: np.ndarray, w: np.ndarray, s: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Componentwise clipping of ``v + s w`` (``np.clip``'s result, without its wrapper cost)."""
    return np.minimum(np.maximum(v + s * w, lo), hi)


def stretch(v: np.ndarray, w: np.ndarray, s: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``v + s (limit - v)`` in the direction of each nonzero ``w`` component."""
    target = np.where(w > 0, hi, lo)
    finite = np.isfinite(target)
    tiny = 1e-12 * (1.0 + np.abs(w).max(initial=0.0))
    moving = np.abs(w) > tiny
    u = np.where(moving & finite, v + s * (np.where(finite, target, 0.0) - v), v + s * w)
    return np.clip(u, lo, hi)


def scale(v: np.ndarray, w: np.ndarray, s: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``v + c(t) s w``, ``c(t) = min(1, largest factor keeping step t inside the box)``."""
    sw = s * w
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(sw > 0, (hi - v) / sw, np.where(sw < 0, (lo - v) / sw, np.inf))
    c = np.clip(np.min(np.where(np.isnan(room), np.inf, room), axis=1), 0.0, 1.0)
    return np.clip(v + c[:, None] * sw, lo, hi)


SATURATIONS = {"clip": clip, "stretch": stretch, "scale": scale}
