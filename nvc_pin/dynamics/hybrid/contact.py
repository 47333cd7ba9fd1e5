"""Stance-phase dynamics: the robot with one point contact held fixed.

A point contact at a named frame is a ``pin.RigidConstraintModel`` of type ``CONTACT_3D``
expressed in ``LOCAL_WORLD_ALIGNED``. ``pin.constraintDynamics`` solves

.. math::  M(q)\\,a + h(q, v) = B u + J_c(q)^T \\lambda,\\qquad J_c(q)\\,a + \\dot J_c v = 0

for the acceleration ``a`` [m/s^2, rad/s^2] and the contact force ``lambda`` [N], and
``pin.computeConstraintDynamicsDerivatives`` gives ``da/dq``, ``da/dv``, ``da/dtau``.

Pinocchio 4.1 facts this module relies on:

* a planar model with ``CONTACT_3D`` has a structurally zero out-of-plane row, so the
  proximal regularisation must be positive (``mu`` ~ 1e-9; ``mu = 0`` returns NaN);
* ``initConstraintDynamics(model, data, models, datas)`` takes four arguments.

Why a contact constraint: it works for any URDF with a floating or prismatic base and a contact
frame given by name, and its derivatives come from Pinocchio. It is the reference; the biped's
controller computes the same stance on its chain pinned at the stance toe
(:class:`~nvc_pin.systems.biped.pinned.PinnedStance`, a 3-dof ABA instead of the 5-dof contact
solve, generated code in the compiled loops; ``python benchmarks/bench_stance.py`` times both),
which is robot specific (one re-rooted chain per stance leg).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import FrameNotFound, InvalidParameter

#: proximal regulariser of the stance contact (1e-9 .. 1e-8 work for a planar CONTACT_3D)
STANCE_MU = 1e-9


def frame_id(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; :class:`FrameNotFound` lists the valid frame names."""
    if not model.existFrame(name):
        raise FrameNotFound(name, [f.name for f in model.frames])
    return int(model.getFrameId(name))


def point_contact(model: pin.Model, frame: str) -> pin.RigidConstraintModel:
    """A ``CONTACT_3D`` constraint holding the origin of ``frame`` fixed in the world."""
    fid = frame_id(model, frame)
    f = model.frames[fid]
    cm = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, model, f.parentJoint, f.placement, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    cm.name = f"contact_{frame}"
    return cm


def contact_workspace(model: pin.Model, frame: str):
    """``(data, cmodels, cdatas)``: a ``pin.Data`` initialised for one point contact at ``frame``."""
    data = model.createData()
    cmodels = pin.StdVec_RigidConstraintModel()
    cmodels.append(point_contact(model, frame))
    cdatas = pin.StdVec_RigidConstraintData()
    cdatas.append(cmodels[0].createData())
    pin.initConstraintDynamics(model, data, cmodels, cdatas)
    return data, cmodels, cdatas


class StanceDynamics:
    """Forward dynamics with the stance point contact at ``frame`` held fixed.

    Args:
        model: the Pinocchio model (not modified).
        B: actuation matrix (nv, nu): ``tau = B u`` [N m per unit of u].
        frame: name of the stance contact frame (e.g. ``"toe1"``).
        mu: proximal regularisation (> 0 for planar models, see the module docstring).
        max_iter: proximal iterations (the accuracy target is 1e-13).

    The methods reuse one ``pin.Data``; returned arrays are fresh copies.
    """

    #: the chain pinned at the stance foot that computes the stance instead (the compiled loops run
    #: the same map on it), with the hip-to-foot length ``leg`` [m]; ``None``: the contact solve, which
    #: the hybrid discretization's fast Python loops inline on this workspace
    chain: pin.Model | None = None
    leg: float = 0.0

    def __init__(self, model: pin.Model, B: np.ndarray, frame: str, mu: float = STANCE_MU, max_iter: int = 10):
        if not mu > 0:
            raise InvalidParameter("mu", mu, "a positive proximal regularisation (1e-9 .. 1e-8)")
        self.model = model
        self.B = np.ascontiguousarray(B, dtype=float)
        self.frame = frame
        self.frame_id = frame_id(model, frame)
        self.data, self.cmodels, self.cdatas = contact_workspace(model, frame)
        # several proximal iterations: with one, the value carries an O(mu) regularisation
        # error that its derivatives do not (measured: 3e-7 with 1 iteration, 1e-9 with 5)
        self.settings = pin.ProximalSettings(1e-13, mu, max_iter)
        #: optional external generalized force ``q -> tau_ext`` (nv,) [N, N m] added to ``B u``
        #: (a push in a simulated plant; the controller's model leaves it ``None``)
        self.tau_ext = None
        #: optional constant generalized force (nv,) [N, N m] added to ``B u``: a push held over a
        #: step like the motor torques (the compiled plant step takes it; see ``HybridDiscretization.step``)
        self.tau_hold: np.ndarray | None = None

    def _tau(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        tau = self.B @ u
        if self.tau_hold is not None:
            tau = tau + self.tau_hold
        return tau if self.tau_ext is None else tau + self.tau_ext(q)

    def acceleration(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Constrained acceleration ``a`` (nv,) [m/s^2, rad/s^2]."""
        return pin.constraintDynamics(
            self.model, self.data, q, v, self._tau(q, u), self.cmodels, self.cdatas, self.settings
        ).copy()

    def contact_force(self) -> np.ndarray:
        """Contact force (3,) [N] in the world-aligned frame of the last call (x, y, z)."""
        return np.asarray(self.cdatas[0].contact_force.linear).copy()

    def derivatives(self, q: np.ndarray, v: np.ndarray, u: np.ndarray):
        """``(a, da/dq, da/dv, da/du)`` with shapes (nv,), (nv, nv), (nv, nv), (nv, nu)."""
        a = pin.constraintDynamics(
            self.model, self.data, q, v, self._tau(q, u), self.cmodels, self.cdatas, self.settings
        )
        a = a.copy()
        pin.computeConstraintDynamicsDerivatives(self.model, self.data, self.cmodels, self.cdatas, self.settings)
        d = self.data
        return a, d.ddq_dq.copy(), d.ddq_dv.copy(), d.ddq_dtau @ self.B
