"""The legged reference and cost against slow, obviously correct twins (the code they replaced):

* :class:`PinocchioLegIK`: the leg IK on Pinocchio's kinematics, one configuration at a time;
* :class:`LoopReference`: the gait reference knot by knot and foot by foot on that IK;
* :class:`LoopCost`: the cost's terms knot by knot (``pin.difference``, ``getFrameJacobian``, one
  ``forces_at`` per knot).

On solo12 and go1, trotting and standing, from several starting states (fixed seeds) and through a
receding horizon (so the warm starts from the last reference are used): the targets agree to
rounding, the legs' joints within the IK's tolerance, the cost and its gradients to rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.systems.legged import LeggedSettings, load_legged, make_legged_controller
from nvc_pin.systems.legged.cost import LeggedCost
from nvc_pin.systems.legged.gait import swing_height, swing_progress
from nvc_pin.systems.legged.legs import IK_DAMPING, IK_ITERATIONS, LegIK
from nvc_pin.systems.legged.reference import IK_TOL, TaskReference

ROBOTS = ["solo12", "go1"]


class PinocchioLegIK(LegIK):
    """:meth:`LegIK.solve_all` on Pinocchio's kinematics, one configuration at a time."""

    def solve_all(self, q, targets, tol=1e-6):
        model, data = self.model, self.data
        q = q.copy()
        nf = len(self.foot_ids)
        J = np.empty((nf, 3, 3))
        for _ in range(IK_ITERATIONS):
            pin.framesForwardKinematics(model, data, q)
            res = targets - np.array([data.oMf[fid].translation for fid in self.foot_ids])
            if float(np.max(np.einsum("ij,ij->i", res, res))) < tol * tol:
                break
            pin.computeJointJacobians(model, data, q)
            for i, fid in enumerate(self.foot_ids):
                J[i] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, self.legs[i][0]]
            JJ = np.matmul(J, J.transpose(0, 2, 1)) + IK_DAMPING * np.eye(3)
            step = np.matmul(J.transpose(0, 2, 1), np.linalg.solve(JJ, res[:, :, None]))[:, :, 0]
            for i in range(nf):
                q[self.legs[i][1]] += step[i]
        return q

    def __init__(self, model, foot_ids):
        super().__init__(model, foot_ids)
        self.data = model.createData()


class LoopReference(TaskReference):
    """The gait reference knot by knot and foot by foot, on :class:`PinocchioLegIK`."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.ik = PinocchioLegIK(self.robot.model, self.legged.foot_ids)

    def _gait(self, x0, X, t, Rz):
        s, nq = self.schedule, self.robot.nq
        N, dt = s.N, s.dt
        heading = Rz[:, 0]
        T = np.full((N + 1, len(self.legged.feet), 3), np.nan)
        period, swing = s.gait.period, s.gait.swing
        stance_time = (1.0 - swing) * period
        feet = self.legged.foot_positions(x0[:nq], self._data)
        feet[:, 2] = self.legged.foot_height
        R0 = pin.Quaternion(x0[3:7]).toRotationMatrix()
        v_err = (R0 @ x0[nq : nq + 3])[:2] - heading[:2] * float(self.commanded_speed(s.t0))
        correction = self.raibert * v_err
        qk = self.legged.x_stand[:nq].copy()
        qk[:3], qk[3:7] = 0.0, (0.0, 0.0, 0.0, 1.0)
        prev, shift = self._ik_prev, 0
        if prev is not None:
            shift = int(round((s.t0 - prev[0]) / dt))
        joints = np.empty((N + 1, nq - 7))
        height = self.legged.x_stand[2]
        down0 = s.phase[0] < 0
        self._footholds[down0] = feet[down0]
        lift = self._footholds.copy()
        landing = np.full((len(self.legged.feet), 2), np.nan)
        for k in range(N + 1):
            for i, ph in enumerate(s.phase[k]):
                if ph < 0:
                    if not np.isnan(landing[i, 0]):  # the first knot on the ground after a swing
                        feet[i, :2] = lift[i, :2] = landing[i]
                        landing[i] = np.nan
                    else:
                        lift[i] = feet[i]
                    continue
                t_td = t[k] + (1.0 - ph) * swing * period
                v_td = float(self.commanded_speed(s.t0 + t_td))
                base = x0[0:2] + heading[:2] * (self.travelled(s.t0, t_td) + 0.5 * stance_time * v_td)
                landing[i] = base + (Rz @ self._stand_feet[i])[:2] + correction
                T[k, i, :2] = lift[i, :2] + swing_progress(ph) * (landing[i] - lift[i, :2])
                T[k, i, 2] = self.legged.foot_height + swing_height(ph, s.gait.height)
            goal = np.where(s.phase[k][:, None] >= 0, T[k], feet)
            rel = (goal - np.array([X[k, 0], X[k, 1], height])) @ Rz
            if prev is not None and 0 <= k + shift <= N:
                qk[7:] = prev[1][k + shift]
            qk = self.ik.solve_all(qk, rel, tol=IK_TOL)
            X[k, 7:nq] = joints[k] = qk[7:nq]
        self._ik_prev = (s.t0, joints)
        X[:-1, nq + 6 :] = np.diff(X[:, 7:nq], axis=0) / dt
        X[-1, nq + 6 :] = X[-2, nq + 6 :]
        self.X_ref = X
        self.targets = T


def trot_controller(legged, task):
    s = LeggedSettings(horizon=0.5, dt=0.01, double=0.3, height=0.35 * float(legged.x_stand[2]), speed=0.3)
    return make_legged_controller(legged, task, s if task == "trot" else LeggedSettings())


def perturbed(legged, rng, scale):
    """The standing state moved: base position and turn, joints, velocities."""
    model = legged.robot.model
    dq = scale * rng.normal(size=model.nv)
    q = pin.integrate(model, legged.x_stand[: model.nq], dq)
    return np.concatenate([q, scale * rng.normal(size=model.nv)])


@pytest.fixture(scope="module", params=ROBOTS)
def legged(request):
    return load_legged(request.param)


def test_batched_leg_kinematics_are_pinocchios(legged):
    model = legged.robot.model
    data = model.createData()
    ik = LegIK(model, legged.foot_ids)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = perturbed(legged, rng, 0.5)[: model.nq]
        M = pin.XYZQUATToSE3(q[:7])
        p, J = ik.kinematics(q[None, 7:], (M.rotation[None], M.translation[None]))
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        for i, fid in enumerate(legged.foot_ids):
            assert np.allclose(p[0, i], data.oMf[fid].translation, rtol=0, atol=1e-14)
            Jf = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, ik.legs[i][0]]
            assert np.allclose(J[0, i], Jf, rtol=0, atol=1e-14)


def assert_same_reference(new, old, legged, tol):
    """Targets to rounding; joints whose feet are within the IK's tolerance of the old joints' feet."""
    nq = legged.robot.nq
    assert np.array_equal(np.isnan(new.targets), np.isnan(old.targets))
    ok = ~np.isnan(old.targets)
    assert np.allclose(new.targets[ok], old.targets[ok], rtol=1e-12, atol=1e-14)
    # standing: the gravity compensation of the posture the IK found (its joints to rounding)
    assert np.allclose(new.U_ref, old.U_ref, rtol=1e-9, atol=1e-9)
    assert np.allclose(new.X_ref[:, :7], old.X_ref[:, :7], rtol=1e-12, atol=1e-14)
    assert np.array_equal(new.X_ref[:, nq : nq + 6], old.X_ref[:, nq : nq + 6])
    data = legged.robot.model.createData()
    q = legged.x_stand[:nq].copy()
    q[:3], q[3:7] = 0.0, (0.0, 0.0, 0.0, 1.0)
    for k in range(new.X_ref.shape[0]):
        q[7:] = new.X_ref[k, 7:nq]
        p_new = legged.foot_positions(q, data)
        q[7:] = old.X_ref[k, 7:nq]
        p_old = legged.foot_positions(q, data)
        assert np.abs(p_new - p_old).max() <= 2 * tol, k
    # the joints' rates are differences of the joints over dt
    dq = np.abs(new.X_ref[:, 7:nq] - old.X_ref[:, 7:nq]).max()
    assert np.abs(new.X_ref[:, nq + 6 :] - old.X_ref[:, nq + 6 :]).max() <= 2 * dq / new.schedule.dt + 1e-12


@pytest.mark.parametrize("task", ["trot", "stand"])
def test_reference_is_the_loop_references(legged, task):
    c = trot_controller(legged, task)
    disc, cost = c.problem.discretization, c.problem.cost_model
    new = cost.reference
    old = LoopReference(legged, disc.modes, disc.schedule, new.speed, new.ramp)
    tol = IK_TOL if task == "trot" else 1e-6
    dt = disc.dt
    for seed in range(3):
        rng = np.random.default_rng(seed)
        new._ik_prev = old._ik_prev = new._ik_start = old._ik_start = None
        new.heading = old.heading = None
        x = perturbed(legged, rng, 0.02)
        t0 = [0.0, 0.37, 1.21][seed]
        # a receding horizon: one knot on, then two, then a jump back (the warm starts' shifts)
        for t in (t0, t0 + dt, t0 + 3 * dt, t0 + dt):
            x = x + 0.002 * np.concatenate([np.zeros(legged.robot.nq), rng.normal(size=legged.robot.nv)])
            disc.start(t, x)
            new.start(x)
            old.start(x)
            assert_same_reference(new, old, legged, tol)


class LoopCost(LeggedCost):
    """The legged cost's terms knot by knot (Pinocchio's difference and frame Jacobians)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._data = self.robot.model.createData()

    def _state_terms(self, X, dt, grad):
        E = self.manifold_errors(X)
        WE = E * self._Qd
        J = 0.5 * dt * float(np.einsum("ki,ki->", E[:-1], WE[:-1])) + 0.5 * self.weights.terminal * float(E[-1] @ WE[-1])
        if not grad:
            return J, None
        G = WE.copy()
        G[:-1] *= dt
        G[-1] *= self.weights.terminal
        nv = self.robot.nv
        Jq = self.manifold.difference_jacobians(self.X_ref, X)[:, :nv, :nv]
        for k in range(X.shape[0]):
            G[k, :nv] = Jq[k].T @ G[k, :nv]
        return J, G

    def manifold_errors(self, X):
        nq, nv = self.robot.nq, self.robot.nv
        E = np.empty((X.shape[0], 2 * nv))
        E[:, nv:] = X[:, nq:] - self.X_ref[:, nq:]
        for k in range(X.shape[0]):
            E[k, :nv] = pin.difference(self.robot.model, self.X_ref[k, :nq], X[k, :nq])
        return E

    def _swing_terms(self, X, dt, G):
        model, data = self.robot.model, self._data
        J = 0.0
        ids = self.legged.foot_ids
        nq, nv = model.nq, model.nv
        for k in range(X.shape[0] - 1):
            tk = self.targets[k]
            swing = np.flatnonzero(~np.isnan(tk[:, 0]))
            if swing.size == 0:
                continue
            q = X[k, :nq]
            pin.framesForwardKinematics(model, data, q)
            if G is not None:
                pin.computeJointJacobians(model, data, q)
            for i in swing:
                r = data.oMf[ids[i]].translation - tk[i]
                J += 0.5 * dt * self.w_swing * float(r @ r)
                if G is not None:
                    Jf = pin.getFrameJacobian(model, data, ids[i], pin.LOCAL_WORLD_ALIGNED)[:3]
                    G[k, :nv] += dt * self.w_swing * (Jf.T @ r)
        return J

    def _force_terms(self, X, U, dt, G, Gu):
        s = self.schedule
        N = U.shape[0]
        down = s.down[:N]
        F = np.zeros((N, down.shape[1], 3))
        for k in np.flatnonzero(down.any(axis=1)):
            F[k] = self.disc.forces_at(k, X[k], U[k])
        pen, _ = self._force_penalty(F)
        pen = np.where(down, pen, 0.0)
        J = dt * float(pen.sum())
        if G is not None and J > 0:
            for k in np.flatnonzero(pen.any(axis=1)):
                lam, dx, du, feet = self.disc.force_jacobians_at(k, X[k], U[k])
                g = self._force_penalty(lam.reshape(-1, 3))[1].reshape(-1)
                G[k] += dt * (g @ dx)
                Gu[k] += dt * (g @ du)
        return J


def close(a, b, rtol=1e-12):
    """``a`` is ``b`` to rounding: relative to the largest entry of ``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.abs(a - b).max(initial=0.0) <= rtol * max(np.abs(b).max(initial=0.0), 1e-300)


@pytest.mark.parametrize("task", ["trot", "stand"])
def test_cost_is_the_loop_costs(legged, task):
    c = trot_controller(legged, task)
    p = c.problem
    disc, cost = p.discretization, p.cost_model
    twin = LoopCost(legged, disc, cost.weights, cost.speed, cost.reference.ramp)
    twin.reference = cost.reference  # the same references
    nq = legged.robot.nq
    for seed in range(3):
        rng = np.random.default_rng(10 + seed)
        t0 = [0.0, 0.37, 1.21][seed]
        x0 = perturbed(legged, rng, 0.02)
        disc.start(t0, x0)
        cost.start(x0)
        U = cost.U_ref + 0.05 * legged.torque_limit * rng.uniform(-1, 1, cost.U_ref.shape)
        if seed == 2:
            cost.weights.mu = twin.weights.mu = 0.05  # the friction cone's term acts
        X = disc.rollout(x0, U).copy()
        assert np.isfinite(X).all()
        # off the rollout too (the forces recomputed, not the rollout's): states moved by a little
        Y = X.copy()
        for k in range(Y.shape[0]):
            Y[k] = np.concatenate([pin.integrate(legged.robot.model, X[k, :nq], 0.01 * rng.normal(size=legged.robot.nv)),
                                   X[k, nq:] + 0.05 * rng.normal(size=legged.robot.nv)])
        for Z in (X, Y):
            J_new, G_new, Gu_new = cost.total_and_gradients(Z, U, p.dt)
            J_old, G_old, Gu_old = twin.total_and_gradients(Z, U, p.dt)
            assert close(J_new, J_old) and close(cost.total(Z, U, p.dt), twin.total(Z, U, p.dt))
            assert close(G_new, G_old) and close(Gu_new, Gu_old)
            for name in ("_swing_terms", "_state_terms"):
                Ga, Gb = np.zeros_like(G_old), np.zeros_like(G_old)
                if name == "_swing_terms":
                    a, b = cost._swing_terms(Z, p.dt, Ga), twin._swing_terms(Z, p.dt, Gb)
                else:
                    (a, Ga), (b, Gb) = cost._state_terms(Z, p.dt, True), twin._state_terms(Z, p.dt, True)
                assert close(a, b) and close(Ga, Gb), name
            if task == "trot":
                assert twin._swing_terms(Z, p.dt, None) > 0
        if seed == 2:
            cost.weights.mu = twin.weights.mu = 0.6
            assert twin._force_terms(X, U, p.dt, None, None) > 0
