"""Coordinate relabelling: after touchdown the swing leg becomes the stance leg.

The model always treats one leg as the stance leg (its contact frame holds the stance
constraint). At impact the two legs swap roles, so the reset swaps their coordinates:
``q[leg1] <-> q[leg2]`` and ``v[leg1] <-> v[leg2]``. On the tangent space the map is a
constant permutation ``P`` (2nv, 2nv), which is also its Jacobian.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter, JointNotFound


class Relabelling:
    """Swap the coordinates of pairs of joints with the same type.

    Args:
        model: the Pinocchio model.
        pairs: joint-name pairs to swap, e.g. ``[("leg1", "leg2")]``.
    """

    def __init__(self, model: pin.Model, pairs: Sequence[tuple[str, str]]):
        self.model = model
        self.pairs = [tuple(p) for p in pairs]
        nq, nv = model.nq, model.nv
        perm_q, perm_v = np.arange(nq), np.arange(nv)
        names = list(model.names)[1:]
        for a, b in self.pairs:
            for n in (a, b):
                if not model.existJointName(n):
                    raise JointNotFound(n, names)
            ja, jb = model.joints[model.getJointId(a)], model.joints[model.getJointId(b)]
            if ja.shortname() != jb.shortname():
                raise InvalidParameter("pairs", (a, b), "pairs of joints of the same type")
            qa, qb = np.arange(ja.idx_q, ja.idx_q + ja.nq), np.arange(jb.idx_q, jb.idx_q + jb.nq)
            va, vb = np.arange(ja.idx_v, ja.idx_v + ja.nv), np.arange(jb.idx_v, jb.idx_v + jb.nv)
            perm_q[qa], perm_q[qb] = perm_q[qb].copy(), perm_q[qa].copy()
            perm_v[va], perm_v[vb] = perm_v[vb].copy(), perm_v[va].copy()
        #: index arrays: new[i] = old[perm[i]]
        self.perm_x = np.concatenate([perm_q, nq + perm_v])
        self.perm_dx = np.concatenate([perm_v, nv + perm_v])
        self.P = np.eye(2 * nv)[self.perm_dx]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The relabelled state (nq+nv,)."""
        return x[self.perm_x]

    def tangent(self, dx: np.ndarray) -> np.ndarray:
        """A relabelled tangent vector or the rows of a Jacobian (2nv, ...)."""
        return dx[self.perm_dx]
