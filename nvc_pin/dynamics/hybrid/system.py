"""A legged hybrid system: stance dynamics, a touchdown guard and the reset map.

.. math::
    \\dot x = f(x, u) \\;\\text{(stance contact held)}\\quad\\text{while } \\phi(x) > 0,\\qquad
    x^+ = \\Delta(x^-) = R(\\Omega(x^-))\\quad\\text{when } \\phi \\text{ crosses } 0 \\text{ (armed)},

with ``Omega`` the plastic impact at the swing foot (:mod:`.impact`) and ``R`` the
relabelling that swaps stance and swing legs (:mod:`.relabel`). Because of ``R`` the
model's stance foot is always ``stance_frame``; one set of dynamics serves every step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .contact import StanceDynamics
from .guard import FootGuard
from .impact import PlasticImpact
from .relabel import Relabelling


class LeggedHybridSystem:
    """Stance/swing feet by frame name, the legs to swap at touchdown by joint name.

    Args:
        model: the Pinocchio model (planar or spatial, with a floating or prismatic base).
        B: actuation (nv, nu).
        stance_frame, swing_frame: contact frames of the stance and the swing foot.
        swap_joints: joint pairs swapped at touchdown, e.g. ``[("leg1", "leg2")]``.
        ground_height: ground level [m]; min_lead: see :class:`FootGuard` [m].
        backward: count backward steps too (:class:`FootGuard`).
        stance: the stance dynamics, if not the contact solve ``StanceDynamics(model, B,
            stance_frame)`` (e.g. the biped's :class:`~nvc_pin.systems.biped.pinned.PinnedStance`).
    """

    def __init__(
        self,
        model: pin.Model,
        B: np.ndarray,
        stance_frame: str,
        swing_frame: str,
        swap_joints: Sequence[tuple[str, str]],
        ground_height: float = 0.0,
        min_lead: float = 0.05,
        backward: bool = False,
        stance: StanceDynamics | None = None,
    ):
        self.model = model
        self.stance = StanceDynamics(model, B, stance_frame) if stance is None else stance
        self.guard = FootGuard(model, swing_frame, stance_frame, ground_height, min_lead, backward)
        self.impact = PlasticImpact(model, swing_frame)
        self.relabel = Relabelling(model, swap_joints)

    def reset(self, x: np.ndarray) -> np.ndarray:
        """``Delta(x-) = R(Omega(x-))``."""
        return self.relabel(self.impact(x))

    def reset_jacobian(self, x: np.ndarray):
        """``(Delta(x-), D Delta)`` with ``D Delta = P D Omega`` (2nv, 2nv)."""
        xo, D = self.impact.jacobian(x)
        return self.relabel(xo), self.relabel.tangent(D)
