"""The output side of a central difference: ``y (-) y0`` on the tangent space, exact for tiny steps.

``pin.difference`` on a continuous joint (SO(2), stored as ``(cos, sin)``) returns exactly 0 when
the rounded trace of ``R0^T R1`` exceeds 2, which happens for about half the angle differences
below ~1e-8 rad (Pinocchio 4.1, ``SpecialOrthogonalOperationTpl<2>::log``: ``tr > 2 -> theta = 0``).
A central difference reads differences of 1e-11 rad, so there it would read 0 for one side and
halve the derivative. :func:`tangent_difference` therefore takes those joints' entries from
``atan2(c0 s1 - s0 c1, c0 c1 + s0 s1)``, exact to rounding at any size, and the rest from
:meth:`~nvc_pin.model.manifold.StateManifold.difference`.
"""

from __future__ import annotations

import numpy as np

from ..model.manifold import StateManifold
from ..model.robot import Robot


class TangentDifference:
    """``y (-) y0`` (2nv,) of two states of ``robot`` (see the module)."""

    def __init__(self, robot: Robot):
        self.manifold = StateManifold(robot)
        model = robot.model
        so2 = [
            (model.joints[j].idx_q, model.joints[j].idx_v)
            for j in range(1, model.njoints)
            if model.joints[j].nq == 2 and model.joints[j].nv == 1
        ]
        self.iq = np.array([q for q, _ in so2], dtype=int)
        self.iv = np.array([v for _, v in so2], dtype=int)

    def __call__(self, y0: np.ndarray, y: np.ndarray) -> np.ndarray:
        d = self.manifold.difference(y0, y)
        if self.iq.size:
            c0, s0, c1, s1 = y0[self.iq], y0[self.iq + 1], y[self.iq], y[self.iq + 1]
            d[self.iv] = np.arctan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
        return d
