"""The cost of a legged task: base pose and posture, swing feet, contact forces, torques.

.. math::
    l_k = \\tfrac12 e_k^T Q e_k + \\tfrac12 (u_k - \\bar u_{C_k})^T R_u (u_k - \\bar u_{C_k})
        + \\sum_{i\\ \\mathrm{swing}} \\tfrac{w_s}2 |p_i(q_k) - p^*_{ik}|^2
        + \\sum_{i\\ \\mathrm{stance}} \\tfrac{w_f}2 \\left( [f_{min} - f_{iz}]_+^2 + [|f_{it}| - \\mu f_{iz}]_+^2 \\right),
    \\qquad m = \\tfrac12 e_N^T P e_N

* ``e_k = x_k (-) x^*_k`` on the tangent space (Pinocchio's free-flyer difference: base position and
  orientation in the base frame, joints, velocities) against the reference ``x*_k``: the standing
  state, its base carried forward at the commanded speed for a trot;
* ``ubar_C``: the gravity-compensating torques of the step's contact set at the standing posture
  (:meth:`ContactModes.gravity_torques <nvc_pin.systems.legged.contact.ContactModes.gravity_torques>`),
  so that holding the stance costs nothing;
* swing feet follow ``p*``: the height bump of :func:`~nvc_pin.systems.legged.gait.swing_height`, and
  in the plane the foot's standing place under the reference base at its touchdown time, moved on
  by half a stance at the commanded speed, plus ``sqrt(h / g)`` times the base's horizontal velocity
  error (Raibert's foot placement); the reference's legs reach their feet by inverse kinematics
  (:class:`~nvc_pin.systems.legged.legs.LegIK`), stance legs on their footholds;
* the contact forces ``f`` that the stance solve returns (after a touchdown impulse) are charged
  where they leave the friction cone (``mu``) or fall below ``f_min`` (unilateral contact).

Weights come from the model (:class:`LeggedWeights`): each term is an error divided by a tolerance
that scales with the robot (its standing height, its torque limits, its weight), squared, so a term
costs 1 when its error equals its tolerance. The feedback gains' quadratic model is ``Q``, ``P`` and
``R_u`` (the swing and force terms shape the plan only).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from ...model.manifold import StateManifold
from ...ocp.cost_base import Cost
from .discretization import ScheduledContactEuler
from .gait import swing_height
from .legs import LegIK
from .robots import LeggedRobot

#: foot-position tolerance of the reference's inverse kinematics [m]
IK_TOL = 1e-5


@dataclass
class LeggedWeights:
    """Tolerances of the legged cost's terms (each term is ``(error / tolerance)^2 / 2``).

    Attributes:
        base_position: base position [m]; base_orientation [rad]; joints [rad];
        base_velocity [m/s]; base_rate [rad/s]; joint_rate [rad/s];
        torque: torque around the gravity compensation [N m] (per joint, as a fraction of its limit);
        swing: swing-foot position [m]; force: contact force beyond the cone [N] (as a fraction of
        the weight); terminal: ``P = terminal * Q``.
        mu: friction coefficient of the cone; f_min: least normal force of a stance foot, as a
            fraction of the weight per foot.
    """

    base_position: float
    base_orientation: float
    joints: float
    base_velocity: float
    base_rate: float
    joint_rate: float
    torque: np.ndarray
    swing: float
    force: float
    terminal: float = 10.0
    mu: float = 0.6
    f_min: float = 0.05

    @classmethod
    def from_model(cls, legged: LeggedRobot) -> LeggedWeights:
        """Tolerances from the robot's size: positions 4 % of the standing height, the orientation
        2 degrees, joints 0.2 rad; velocities those over 0.25 s; torques 30 % of the limit; swing
        feet 1 cm; forces 5 % of the weight."""
        h = float(legged.x_stand[2])
        return cls(base_position=0.04 * h, base_orientation=np.deg2rad(2.0), joints=0.2,
                   base_velocity=0.04 * h / 0.25, base_rate=np.deg2rad(2.0) / 0.25, joint_rate=0.2 / 0.25 * 4,
                   torque=0.3 * legged.torque_limit, swing=0.01, force=0.05 * legged.weight)

    def describe(self) -> dict:
        d = asdict(self)
        d["torque"] = np.asarray(self.torque).tolist()
        return d


class LeggedCost(Cost):
    """The legged task's cost (see the module) on the discretization's contact schedule.

    Args:
        legged: the robot; discretization: its :class:`ScheduledContactEuler` (the schedule, and the
            stance solve whose forces are charged).
        weights: the tolerances (default :meth:`LeggedWeights.from_model`).
        speed: commanded forward speed [m/s] (base frame x at the start of the horizon), reached
            linearly over ``ramp`` [s] from the gait's start.

    Call :meth:`start` with the horizon's first state before each update (the controller does).
    """

    def __init__(self, legged: LeggedRobot, discretization: ScheduledContactEuler,
                 weights: LeggedWeights | None = None, speed: float = 0.0, ramp: float = 1.0):
        self.legged, self.robot = legged, legged.robot
        self.disc = discretization
        self.schedule = discretization.schedule
        self.manifold = StateManifold(self.robot)
        self.weights = w = weights or LeggedWeights.from_model(legged)
        self.speed, self.ramp = float(speed), float(ramp)
        model = self.robot.model
        self.ik = LegIK(model, legged.foot_ids)
        self.consistent = False
        #: the commanded heading [rad] of a gait (``None``: the first horizon's yaw)
        self.heading: float | None = None
        self._ik_start: np.ndarray | None = None  # the standing reference's last joints
        self._ik_prev: tuple[float, np.ndarray] | None = None  # a gait reference's (t0, joints per step)
        #: Raibert's foot-placement gain [s]: sqrt(standing height / g)
        self.raibert = float(np.sqrt(legged.x_stand[2] / np.linalg.norm(model.gravity.linear)))
        nv = model.nv
        tol = np.concatenate([[w.base_position] * 3, [w.base_orientation] * 3, [w.joints] * (nv - 6),
                              [w.base_velocity] * 3, [w.base_rate] * 3, [w.joint_rate] * (nv - 6)])
        self.Q = np.diag(1.0 / tol**2)
        self.P = w.terminal * self.Q
        self.R_u = np.diag(1.0 / np.asarray(w.torque, dtype=float) ** 2)
        self._Qd, self._Rd = np.diag(self.Q).copy(), np.diag(self.R_u).copy()
        self.w_swing = 1.0 / w.swing**2
        self.w_force = 1.0 / w.force**2
        self.f_min = w.f_min * legged.weight / len(legged.feet)
        q0 = legged.x_stand[: model.nq]
        self._data = model.createData()
        self._stand_feet = legged.foot_positions(q0, self._data) - q0[:3]  # offsets from the base [m]
        axis = self._stand_feet[:2].mean(axis=0) - self._stand_feet[2:].mean(axis=0)
        self._stand_yaw = float(np.arctan2(axis[1], axis[0]))  # the feet's heading when standing
        self._u_ref: dict[tuple[bool, ...], np.ndarray] = {}
        self.u_ref = self._mode_torques((True,) * len(legged.feet))
        self.start(legged.x_stand)

    def _mode_torques(self, down) -> np.ndarray:
        key = tuple(bool(d) for d in down)
        if key not in self._u_ref:
            q0 = self.legged.x_stand[: self.robot.nq]
            self._u_ref[key] = self.disc.modes.gravity_torques(q0, key)[0] if any(key) else np.zeros(self.robot.nu)
        return self._u_ref[key]

    # ------------------------------------------------------------ reference
    def commanded_speed(self, t) -> np.ndarray:
        """The commanded forward speed at times ``t`` [s]: ``speed`` ramped from the gait's start."""
        t = np.asarray(t, dtype=float) - self.schedule.gait.start
        if self.ramp <= 0:
            return np.where(t >= 0, self.speed, 0.0)
        return self.speed * np.clip(t / self.ramp, 0.0, 1.0)

    def travelled(self, t0: float, t) -> np.ndarray:
        """Distance [m] the commanded speed covers from ``t0`` to ``t0 + t`` (exact for the ramp)."""
        def dist(t):
            t = np.asarray(t, dtype=float) - self.schedule.gait.start
            if self.ramp <= 0:
                return self.speed * np.maximum(t, 0.0)
            tc = np.clip(t, 0.0, self.ramp)
            return self.speed * (0.5 * tc**2 / self.ramp + np.maximum(t - self.ramp, 0.0))
        return dist(t0 + np.asarray(t, dtype=float)) - dist(t0)

    def start(self, x0: np.ndarray) -> None:
        """The references of the horizon that starts at ``x0`` (nq+nv,) at the schedule's ``t0``:
        the base carried from ``x0``'s position (its height and roll and pitch the standing ones) at
        the commanded speed along the commanded heading (:attr:`heading`); the swing-foot targets, and the swing legs'
        joints by inverse kinematics onto them (their rates by differences); each step's torque
        reference."""
        s, model = self.schedule, self.robot.model
        N, dt, nq = s.N, s.dt, model.nq
        xs = self.legged.x_stand
        if self.heading is None:  # the commanded heading: the first state's, held from then on
            self.heading = _yaw(x0[3:7])
        yaw = self.heading
        heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        Rz = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        quat = pin.Quaternion(Rz).coeffs()
        X = np.tile(xs, (N + 1, 1))
        t = dt * np.arange(N + 1)
        X[:, 0:2] = x0[0:2] + np.outer(self.travelled(s.t0, t), heading[:2])
        X[:, 3:7] = quat
        X[:, nq] = self.commanded_speed(s.t0 + t)  # base-frame forward velocity
        self.U_ref = np.array([self._mode_torques(s.down[k]) for k in range(N)])
        if not np.any(s.phase >= 0):  # standing: the base above its feet, the legs reaching them
            self._stand_on_feet(x0, X)
            return
        # swing targets (N+1, nfeet, 3); NaN on the ground
        T = np.full((N + 1, len(self.legged.feet), 3), np.nan)
        period, swing = self.schedule.gait.period, self.schedule.gait.swing
        stance_time = (1.0 - swing) * period if np.isfinite(period) else 0.0
        swinging = bool(np.any(s.phase >= 0))
        # where each foot is: on the ground where it stands at x0, then where it touches down
        feet = self.legged.foot_positions(x0[:nq], self._data)
        feet[:, 2] = self.legged.foot_height
        # Raibert's correction: a base moving faster than commanded steps further, by sqrt(h / g) per m/s
        R0 = pin.Quaternion(x0[3:7]).toRotationMatrix()
        v_err = (R0 @ x0[nq : nq + 3])[:2] - heading[:2] * float(self.commanded_speed(s.t0))
        correction = self.raibert * v_err
        Rw = Rz.T
        qk = self.legged.x_stand[:nq].copy()
        qk[:3], qk[3:7] = 0.0, (0.0, 0.0, 0.0, 1.0)
        # warm starts: the last reference's joints at the same time (a receding horizon moves on by
        # a step or two, so most knots start within micrometres of their solution)
        prev, shift = self._ik_prev, 0
        if prev is not None:
            shift = int(round((s.t0 - prev[0]) / dt))
        joints = np.empty((N + 1, nq - 7))
        for k in range(N + 1):
            for i, ph in enumerate(s.phase[k]):
                if ph < 0:
                    continue
                t_td = t[k] + (1.0 - ph) * swing * period
                v_td = float(self.commanded_speed(s.t0 + t_td))
                base = x0[0:2] + heading[:2] * (self.travelled(s.t0, t_td) + 0.5 * stance_time * v_td)
                T[k, i, :2] = base + (Rz @ self._stand_feet[i])[:2] + correction
                T[k, i, 2] = self.legged.foot_height + swing_height(ph, self.schedule.gait.height)
                feet[i, :2] = T[k, i, :2]
            if swinging:  # a gait: every leg on its foot's point (stance) or target (swing), in the base's frame
                goal = np.where(s.phase[k][:, None] >= 0, T[k], feet)
                rel = (goal - np.array([X[k, 0], X[k, 1], xs[2]])) @ Rw.T
                if prev is not None and 0 <= k + shift <= N:
                    qk[7:] = prev[1][k + shift]
                qk = self.ik.solve_all(qk, rel, tol=IK_TOL)
                X[k, 7:nq] = joints[k] = qk[7:nq]
        if swinging:
            self._ik_prev = (s.t0, joints)
        if swinging and self.consistent:  # velocities and torques consistent with the reference
            self._consistent(X)
        elif swinging:  # the joints' rates along the reference
            X[:-1, nq + 6 :] = np.diff(X[:, 7:nq], axis=0) / dt
            X[-1, nq + 6 :] = X[-2, nq + 6 :]
        self.X_ref = X
        self.targets = T

    def _stand_on_feet(self, x0: np.ndarray, X: np.ndarray) -> None:
        """The standing reference on the feet where they are at ``x0``: the base's heading that of the
        feet (front centre minus hind centre), its horizontal position where the standing pose puts it
        over their centroid, its height the standing one, and each leg's joints by inverse kinematics
        onto its foot; the torques those of its gravity compensation. After a push that slid a foot, the
        posture the cost asks for is one the robot can reach on its feet."""
        nq = self.robot.nq
        feet = self.legged.foot_positions(x0[:nq], self._data)
        nf = len(feet)
        axis = feet[: nf // 2].mean(axis=0) - feet[nf // 2 :].mean(axis=0)
        yaw = float(np.arctan2(axis[1], axis[0])) - self._stand_yaw
        Rz = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        centre = feet.mean(axis=0)
        base = centre - Rz @ self._stand_feet.mean(axis=0)
        q = self.legged.x_stand[:nq].copy()
        q[:3], q[3:7] = 0.0, (0.0, 0.0, 0.0, 1.0)
        if self._ik_start is not None:
            q[7:] = self._ik_start
        goal = (feet - np.array([base[0], base[1], self.legged.x_stand[2]])) @ Rz
        goal[:, 2] = self._stand_feet[:, 2]
        q = self.ik.solve_all(q, goal)
        self._ik_start = q[7:].copy()
        X[:, 0:2] = base[:2]
        X[:, 3:7] = pin.Quaternion(Rz).coeffs()
        X[:, 7:nq] = q[7:]
        # the torques that hold that posture (not the nominal stance's: feet that slid apart would
        # otherwise be squeezed or spread by the difference)
        self.U_ref[:] = self.disc.modes.gravity_torques(X[0, :nq], (True,) * nf)[0]
        self.X_ref = X
        self.targets = np.full((X.shape[0], nf, 3), np.nan)

    def _consistent(self, X: np.ndarray) -> None:
        """Set the reference's velocities to the Euler step's (``v_{k+1} = (q_k (-) q_{k+1}) / dt``) and
        ``U_ref`` to the inverse dynamics of its accelerations in each step's contact set (least-squares
        torques and forces, :meth:`ContactModes.inverse_dynamics
        <nvc_pin.systems.legged.contact.ContactModes.inverse_dynamics>`)."""
        s, model = self.schedule, self.robot.model
        nq, dt, N = model.nq, s.dt, s.N
        for k in range(N):
            X[k + 1, nq:] = pin.difference(model, X[k, :nq], X[k + 1, :nq]) / dt
        X[0, nq:] = X[1, nq:]
        for k in range(N):
            a = (X[k + 1, nq:] - X[k, nq:]) / dt
            u = self.disc.modes.inverse_dynamics(X[k, :nq], X[k, nq:], a, s.keys[k])[0]
            self.U_ref[k] = np.clip(u, -self.legged.torque_limit, self.legged.torque_limit)

    # ------------------------------------------------------------ terms
    def _state_terms(self, X, dt, grad: bool):
        E = self.manifold_errors(X)
        WE = E * self._Qd
        J = 0.5 * dt * float(np.einsum("ki,ki->", E[:-1], WE[:-1])) + 0.5 * self.weights.terminal * float(E[-1] @ WE[-1])
        if not grad:
            return J, None
        G = WE.copy()
        G[:-1] *= dt
        G[-1] *= self.weights.terminal
        nq, nv = self.robot.nq, self.robot.nv
        for k in range(X.shape[0]):
            G[k, :nv] = pin.dDifference(self.robot.model, self.X_ref[k, :nq], X[k, :nq], pin.ARG1).T @ G[k, :nv]
        return J, G

    def manifold_errors(self, X: np.ndarray) -> np.ndarray:
        """Tangent errors ``X[k] (-) X_ref[k]`` (N+1, 2nv)."""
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

    def _force_penalty(self, f: np.ndarray):
        """Penalty of forces (..., 3) (shape (...)) and its gradient (..., 3)."""
        mu, fmin = self.weights.mu, self.f_min
        fz = f[..., 2]
        ft = np.sqrt(f[..., 0] ** 2 + f[..., 1] ** 2)
        a = np.maximum(0.0, fmin - fz)
        b = np.maximum(0.0, ft - mu * fz)
        pen = 0.5 * self.w_force * (a**2 + b**2)
        g = np.empty_like(f)
        g[..., 2] = self.w_force * (-a - mu * b)
        scale = self.w_force * b / np.where(ft > 0, ft, 1.0)
        g[..., 0] = scale * f[..., 0]
        g[..., 1] = scale * f[..., 1]
        return pen, g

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

    def forces(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The planned contact forces (N, nfeet, 3) [N] of a trajectory."""
        return np.array([self.disc.forces_at(k, X[k], U[k]) for k in range(U.shape[0])])

    # ------------------------------------------------------------ Cost
    def total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        if not np.isfinite(X).all():
            return float("inf")
        with np.errstate(all="ignore"):  # a huge but finite state gives inf, read as such
            return self._total(X, U, dt)

    def _total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        J, _ = self._state_terms(X, dt, False)
        D = U - self.U_ref
        J += 0.5 * dt * float(np.einsum("ki,ki->", D, D * self._Rd))
        J += self._swing_terms(X, dt, None)
        J += self._force_terms(X, U, dt, None, None)
        return J

    def checks_finite_states(self, X: np.ndarray) -> bool:
        return True

    def total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        with np.errstate(all="ignore"):
            return self._total_and_gradients(X, U, dt)

    def _total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        J, G = self._state_terms(X, dt, True)
        D = U - self.U_ref
        RU = D * self._Rd
        J += 0.5 * dt * float(np.einsum("ki,ki->", D, RU))
        Gu = dt * RU
        J += self._swing_terms(X, dt, G)
        J += self._force_terms(X, U, dt, G, Gu)
        return J, G, Gu

    def running(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        raise NotImplementedError("LeggedCost charges per horizon step; use total()")

    def describe(self) -> dict:
        """The weights and why: each tolerance and the model figure it comes from."""
        return {"cost": "legged", "speed": self.speed, "tolerances": self.weights.describe(),
                "why": "each term is (error / tolerance)^2 / 2: positions 4 % of the standing base height "
                       f"({self.legged.x_stand[2]:.3f} m), orientation 2 deg, joints 0.2 rad, velocities those "
                       "over 0.25 s, torques 30 % of each joint's limit around the gravity compensation, swing "
                       f"feet 1 cm, contact forces 5 % of the weight ({self.legged.weight:.1f} N) outside the "
                       f"friction cone (mu {self.weights.mu}) or below {self.weights.f_min:.0%} of a foot's load",
                "terminal": self.weights.terminal}


def _yaw(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
