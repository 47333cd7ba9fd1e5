"""Contact dynamics of a legged robot: point feet held by ``pin.constraintDynamics``, touchdowns by
``pin.impulseDynamics``, with Pinocchio's analytic derivatives.

For a set ``C`` of feet on the ground (a *mode*), each foot is a ``CONTACT_3D``
``RigidConstraintModel`` in ``LOCAL_WORLD_ALIGNED``, and

.. math::  M a + h = \\tau + J_C^T \\lambda,\\qquad J_C a + \\dot J_C v = -K_d J_C v - K_p (p_C - p^*_C)

gives the acceleration ``a`` and the contact forces ``lambda`` [N] (world-aligned, ``z`` up). The
Baumgarte gains ``K_p`` [1/s^2], ``K_d`` [1/s] keep the feet from drifting in a discrete rollout.
``p*`` is a foot's anchor: where it stands at the start of the horizon (:meth:`ContactModes.anchor`);
a foot that touches down inside the horizon gets ``K_p = 0`` (no anchor yet, its velocity is held).
``pin.computeConstraintDynamicsDerivatives`` differentiates both (checked against central
differences, with the corrector, in ``tests/test_legged.py``).

A touchdown of the feet of mode ``C`` is the plastic impulse ``v+ = impulseDynamics(q, v-)``
(``r = 0``): every foot of ``C`` leaves with zero velocity. Its derivatives
(``computeImpulseDynamicsDerivatives``) give ``dv+/dq = data.ddq_dq`` and
``dv+/dv- = I + data.ddq_dv`` (Pinocchio's ``ddq_dv`` is that of ``v+ - v-``).

One ``pin.Data`` and constraint data per mode, made on first use and reused.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter

#: proximal regularisation and iterations of the contact solves (3D point feet of a 3D robot are
#: well posed; the regulariser only guards against a singular leg)
PROX_MU = 1e-10
PROX_ITERS = 20


class StanceDerivatives(NamedTuple):
    """``a``, ``da/dq``, ``da/dv``, ``da/dtau`` (nv x nv each), ``lambda`` (3 nC,) and its
    derivatives ``dlambda/dq``, ``dlambda/dv``, ``dlambda/dtau`` (3 nC x nv)."""

    a: np.ndarray
    da_dq: np.ndarray
    da_dv: np.ndarray
    da_dtau: np.ndarray
    lam: np.ndarray
    dlam_dq: np.ndarray
    dlam_dv: np.ndarray
    dlam_dtau: np.ndarray


class _Mode:
    """The workspace of one contact set."""

    def __init__(self, model: pin.Model, feet: list[int], frames: tuple[int, ...]):
        self.feet = feet
        self.cmodels = pin.StdVec_RigidConstraintModel()
        for i in feet:
            f = model.frames[frames[i]]
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, f.parentJoint, f.placement,
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            cm.name = f"contact_{f.name}"
            self.cmodels.append(cm)
        self.cdatas = pin.StdVec_RigidConstraintData()
        for cm in self.cmodels:
            self.cdatas.append(cm.createData())
        self.data = model.createData()
        pin.initConstraintDynamics(model, self.data, self.cmodels, self.cdatas)


class ContactModes:
    """Stance and touchdown maps of a robot with point feet, for any contact set.

    Args:
        model: the Pinocchio model (free-flyer base); B: actuation (nv, nu).
        foot_ids: the feet's frame indices.
        kp, kd: Baumgarte gains [1/s^2], [1/s] (>= 0).

    A mode is a boolean mask over the feet. The methods reuse the mode's ``pin.Data``; returned
    arrays are copies.
    """

    def __init__(self, model: pin.Model, B: np.ndarray, foot_ids, kp: float = 0.0, kd: float = 0.0):
        for name, g in (("kp", kp), ("kd", kd)):
            if not (np.isfinite(g) and g >= 0):
                raise InvalidParameter(name, g, "a Baumgarte gain >= 0")
        self.model, self.B = model, np.ascontiguousarray(B, dtype=float)
        self.foot_ids = tuple(int(i) for i in foot_ids)
        self.nfeet = len(self.foot_ids)
        self.kp, self.kd = float(kp), float(kd)
        self.settings = pin.ProximalSettings(1e-13, PROX_MU, PROX_ITERS)
        self._modes: dict[tuple[bool, ...], _Mode] = {}
        self._free = model.createData()
        #: anchors (nfeet, 3) [m] and which feet have one (then K_p acts on them)
        self.anchors = np.zeros((self.nfeet, 3))
        self.anchored = np.zeros(self.nfeet, dtype=bool)
        #: counts the writes of anchors and gains into the modes (:meth:`anchor_refresh`): results kept
        #: from an earlier revision are stale
        self.revision = 0

    @property
    def free_data(self) -> pin.Data:
        """A ``pin.Data`` for kinematics (no contact solve uses it)."""
        return self._free

    def mode(self, down) -> _Mode:
        """The workspace of the contact set ``down`` (nfeet,) bool (made once)."""
        ws = self._modes.get(down) if type(down) is tuple else None
        if ws is None:
            key = tuple(bool(d) for d in down)
            ws = self._modes.get(key)
        if ws is None:
            ws = self._modes[key] = _Mode(self.model, [i for i, d in enumerate(key) if d], self.foot_ids)
            self._set_gains(ws)
        return ws

    def workspaces(self) -> list[tuple[tuple[bool, ...], _Mode]]:
        """``(key, workspace)`` of every mode made so far: the contact set (nfeet bools) and its
        constraint models ``cmodels`` (one per foot down, in the feet's order) and data."""
        return list(self._modes.items())

    def anchor(self, q: np.ndarray, down, ground: float | None = None) -> None:
        """Anchor the feet ``down`` (nfeet,) bool where they are at ``q`` (the horizon's first state),
        at height ``ground`` [m] when given (then ``K_p`` pulls a foot that is still above the ground,
        a late touchdown, down onto it); the others lose their anchor (``K_p`` off)."""
        data = self._free
        pin.framesForwardKinematics(self.model, data, q)
        self.anchored = np.array([bool(d) for d in down])
        for i, fid in enumerate(self.foot_ids):
            self.anchors[i] = data.oMf[fid].translation
        if ground is not None:
            self.anchors[:, 2] = ground
        self.anchor_refresh()

    def add_anchors(self, q: np.ndarray, new) -> None:
        """Anchor the feet ``new`` (nfeet,) bool where they are at ``q``, keeping the other anchors
        (a plant's touchdown)."""
        data = self._free
        pin.framesForwardKinematics(self.model, data, q)
        for i, fid in enumerate(self.foot_ids):
            if new[i]:
                self.anchors[i] = data.oMf[fid].translation
        self.anchored = self.anchored | np.asarray(new, dtype=bool)
        self.anchor_refresh()

    def anchor_refresh(self) -> None:
        """Write :attr:`anchors` and :attr:`anchored` into every mode's constraints."""
        for ws in self._modes.values():
            self._set_gains(ws)
        self.revision += 1

    def _set_gains(self, ws: _Mode) -> None:
        for cm, i in zip(ws.cmodels, ws.feet):
            kp = self.kp if self.anchored[i] else 0.0
            cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(kp, self.kd))
            cm.joint2_placement = pin.SE3(np.eye(3), self.anchors[i].copy())

    # ----------------------------------------------------------- stance
    def acceleration(self, q, v, tau, down) -> np.ndarray:
        """``a`` (nv,) [m/s^2, rad/s^2] with the feet ``down`` held (ABA when none are)."""
        ws = self.mode(down)
        if not ws.feet:
            return pin.aba(self.model, ws.data, q, v, tau).copy()
        return pin.constraintDynamics(self.model, ws.data, q, v, tau, ws.cmodels, ws.cdatas, self.settings).copy()

    def forces(self, down) -> np.ndarray:
        """Contact forces (nfeet, 3) [N] of the last :meth:`acceleration` or :meth:`derivatives` of
        mode ``down`` (zero for the feet in the air)."""
        ws = self.mode(down)
        out = np.zeros((self.nfeet, 3))
        if ws.feet:
            out[ws.feet] = np.asarray(ws.data.lambda_c).reshape(-1, 3)
        return out

    def derivatives(self, q, v, tau, down) -> StanceDerivatives:
        """The stance solve and all its derivatives (:class:`StanceDerivatives`)."""
        ws, model = self.mode(down), self.model
        d = ws.data
        if not ws.feet:
            pin.computeABADerivatives(model, d, q, v, tau)
            z = np.zeros((0, model.nv))
            return StanceDerivatives(d.ddq.copy(), d.ddq_dq.copy(), d.ddq_dv.copy(), d.Minv.copy(),
                                     np.zeros(0), z, z, z)
        a = pin.constraintDynamics(model, d, q, v, tau, ws.cmodels, ws.cdatas, self.settings).copy()
        lam = np.asarray(d.lambda_c).copy()
        pin.computeConstraintDynamicsDerivatives(model, d, ws.cmodels, ws.cdatas, self.settings)
        return StanceDerivatives(a, d.ddq_dq.copy(), d.ddq_dv.copy(), d.ddq_dtau.copy(), lam,
                                 d.dlambda_dq.copy(), d.dlambda_dv.copy(), d.dlambda_dtau.copy())

    # ----------------------------------------------------------- touchdown
    def impulse(self, q, v, down) -> np.ndarray:
        """Post-touchdown velocity ``v+`` (nv,): a plastic impact of the feet ``down``."""
        ws = self.mode(down)
        return pin.impulseDynamics(self.model, ws.data, q, v, ws.cmodels, ws.cdatas, 0.0, self.settings).copy()

    def impulse_derivatives(self, q, v, down) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v+, dv+/dq, dv+/dv-)``."""
        ws, model = self.mode(down), self.model
        vp = pin.impulseDynamics(model, ws.data, q, v, ws.cmodels, ws.cdatas, 0.0, self.settings).copy()
        # Pinocchio 4.1 accumulates into data.dvc_dq across calls: clear it, or dv+/dq is wrong
        # (by 1-50 %) from the second call on one contact set (as nvc_pin.dynamics.hybrid.impact does)
        ws.data.dvc_dq[:] = 0.0
        pin.computeImpulseDynamicsDerivatives(model, ws.data, ws.cmodels, ws.cdatas, 0.0, self.settings)
        return vp, ws.data.ddq_dq.copy(), np.eye(model.nv) + ws.data.ddq_dv

    # ----------------------------------------------------------- statics
    def gravity_torques(self, q: np.ndarray, down) -> tuple[np.ndarray, np.ndarray]:
        """``(u, lambda)``: the smallest joint torques (nu,) [N m] that hold ``q`` at rest on the feet
        ``down``, and the contact forces (nfeet, 3) [N] with them: the least-norm solution of
        ``B u + J_C^T lambda = g(q)`` in the metric that charges tangential forces a hundred times a torque
        and normal forces a hundredth (equal loads when the feet are symmetric)."""
        model = self.model
        data = self._free
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        cols = [self.B]
        feet = [i for i in range(self.nfeet) if down[i]]
        for i in feet:
            J = pin.getFrameJacobian(model, data, self.foot_ids[i], pin.LOCAL_WORLD_ALIGNED)[:3]
            cols.append(J.T)
        A = np.hstack(cols)
        # min |u|^2 + |10 lambda_t|^2 + |lambda_n / 10|^2: small torques, and the load on the normals
        # rather than on tangential (squeezing) forces, which use up the friction cone
        nu = self.B.shape[1]
        scale = np.ones(A.shape[1])
        scale[nu:] = 0.1
        scale[nu + 2 :: 3] = 10.0
        sol = np.linalg.lstsq(A * scale, g, rcond=None)[0] * scale
        lam = np.zeros((self.nfeet, 3))
        lam[feet] = sol[nu:].reshape(-1, 3)
        return sol[:nu], lam
