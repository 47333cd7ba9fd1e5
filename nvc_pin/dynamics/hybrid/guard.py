"""Touchdown guard: the swing foot reaching the ground ahead of the stance foot.

.. math::  \\phi(x) = z_{swing}(q) - z_{ground}\\quad [m],

an impact happens when ``phi`` crosses zero from above *and* the swing foot is ahead of
the stance foot by more than ``min_lead`` [m] along the walking direction ``+x``. The
second condition makes the guard ignore the swing foot scuffing the ground at mid-stance
(beside or behind the stance foot), as in every compass-gait style model: a point foot
of a kneeless leg necessarily passes through the ground there.

With ``backward=True`` a *backward step* counts too: the crossing with the swing foot
behind the stance foot by more than ``min_lead`` while the swing foot moves backward
(``xdot_swing < 0``). A robot falling backward catches itself that way; in a forward gait the
swing foot moves forward whenever it is behind the stance foot, so the extra condition never
arms there.

``gradient`` is ``D phi`` (2nv,) on the tangent space: the ``z`` row of the swing frame's
world-aligned Jacobian, zero on the velocities.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .contact import frame_id


class FootGuard:
    """Swing-foot height guard with a lead condition.

    Args:
        model: the Pinocchio model.
        swing_frame, stance_frame: frame names of the swing and stance feet.
        ground_height: ground level ``z`` [m].
        min_lead: how far ahead of the stance foot (``x_swing - x_stance``) the swing foot
            must be for a touchdown to count [m].
        backward: also count a backward step (see the module notes).
    """

    def __init__(
        self, model: pin.Model, swing_frame: str, stance_frame: str, ground_height: float = 0.0,
        min_lead: float = 0.05, backward: bool = False,
    ):
        self.model = model
        self.data = model.createData()
        self.swing_id = frame_id(model, swing_frame)
        self.stance_id = frame_id(model, stance_frame)
        self.swing_frame, self.stance_frame = swing_frame, stance_frame
        self.ground_height = float(ground_height)
        self.min_lead = float(min_lead)
        self.backward = bool(backward)

    def _fk(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.swing_id)
        pin.updateFramePlacement(self.model, self.data, self.stance_id)

    def feet(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (3,) [m] of the swing and stance feet."""
        self._fk(q)
        return self.data.oMf[self.swing_id].translation.copy(), self.data.oMf[self.stance_id].translation.copy()

    def value(self, x: np.ndarray) -> float:
        """``phi(x)``: swing-foot height above the ground [m]."""
        self._fk(x[: self.model.nq])
        return float(self.data.oMf[self.swing_id].translation[2] - self.ground_height)

    def armed(self, x: np.ndarray) -> bool:
        """Whether a crossing at ``x`` is a touchdown: the swing foot ahead of the stance foot by
        more than ``min_lead`` or, with :attr:`backward`, behind it by more and moving backward."""
        sw, st = self.feet(x[: self.model.nq])
        lead = sw[0] - st[0]
        if lead > self.min_lead:
            return True
        if not (self.backward and lead < -self.min_lead):
            return False
        return bool(self.swing_velocity(x)[0] < 0.0)

    def swing_velocity(self, x: np.ndarray) -> np.ndarray:
        """World-aligned linear velocity (3,) [m/s] of the swing foot at ``x``."""
        nq = self.model.nq
        pin.forwardKinematics(self.model, self.data, x[:nq], x[nq:])
        return pin.getFrameVelocity(self.model, self.data, self.swing_id, pin.LOCAL_WORLD_ALIGNED).linear.copy()

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """``D phi`` (2nv,) on the tangent space [m per unit of dx]."""
        q = x[: self.model.nq]
        nv = self.model.nv
        J = pin.computeFrameJacobian(self.model, self.data, q, self.swing_id, pin.LOCAL_WORLD_ALIGNED)
        g = np.zeros(2 * nv)
        g[:nv] = J[2]
        return g
