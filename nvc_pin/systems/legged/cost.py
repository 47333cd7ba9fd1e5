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

from ...ocp.cost_base import Cost
from .discretization import ScheduledContactEuler
from .legs import LegIK, cross
from .reference import TaskReference
from .robots import LeggedRobot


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
    def from_model(cls, legged: LeggedRobot, gait: bool = False) -> LeggedWeights:
        """Tolerances from the robot's size: positions 4 % of the standing height, the orientation
        2 degrees, joints 0.2 rad; velocities those over 0.25 s; torques 30 % of the limit; swing
        feet 1 cm; forces 5 % of the weight. The terminal factor is 10 standing and 1 for a ``gait``:
        a gait's horizon ends at any phase, often in a swing whose joint rates the prediction lags,
        and ten times that error outweighed the whole horizon (the swing legs' terminal rates were
        most of ``J``, and the robot fell)."""
        h = float(legged.x_stand[2])
        return cls(base_position=0.04 * h, base_orientation=np.deg2rad(2.0), joints=0.2,
                   base_velocity=0.04 * h / 0.25, base_rate=np.deg2rad(2.0) / 0.25, joint_rate=0.2 / 0.25 * 4,
                   torque=0.3 * legged.torque_limit, swing=0.01, force=0.05 * legged.weight,
                   terminal=1.0 if gait else 10.0)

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
        self.manifold = discretization.manifold
        self.weights = w = weights or LeggedWeights.from_model(legged, gait=np.isfinite(self.schedule.gait.period))
        model = self.robot.model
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
        self._legs = LegIK(model, legged.foot_ids)
        #: the references (:class:`~nvc_pin.systems.legged.reference.TaskReference`)
        self.reference = TaskReference(legged, discretization.modes, self.schedule, speed, ramp)
        self.u_ref = self.reference.u_stand
        self.start(legged.x_stand)

    # ------------------------------------------------------------ reference
    def start(self, x0: np.ndarray) -> None:
        """The references of the horizon that starts at ``x0`` (:meth:`TaskReference.start
        <nvc_pin.systems.legged.reference.TaskReference.start>`)."""
        self.reference.start(x0)

    @property
    def X_ref(self) -> np.ndarray:
        """Reference states (N+1, nx)."""
        return self.reference.X_ref

    @property
    def U_ref(self) -> np.ndarray:
        """Reference torques (N, nu) [N m]."""
        return self.reference.U_ref

    @property
    def targets(self) -> np.ndarray:
        """Swing-foot targets (N+1, nfeet, 3) [m], NaN for a foot on the ground."""
        return self.reference.targets

    @property
    def speed(self) -> float:
        """Commanded forward speed [m/s]."""
        return self.reference.speed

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
        nv = self.robot.nv
        Jq = self.manifold.configuration_difference_jacobians(self.X_ref, X)
        G[:, :nv] = np.einsum("kij,ki->kj", Jq, G[:, :nv])
        return J, G

    def manifold_errors(self, X: np.ndarray) -> np.ndarray:
        """Tangent errors ``X[k] (-) X_ref[k]`` (N+1, 2nv)."""
        return self.manifold.differences(self.X_ref[: X.shape[0]], X)

    def _swing_terms(self, X, dt, G):
        """The swing feet's term over the knots ``0..N-1`` at once: the feet by the legs' batched
        kinematics (:meth:`LegIK.kinematics <nvc_pin.systems.legged.legs.LegIK.kinematics>`) under each
        knot's base, their world-aligned Jacobians' base columns ``[R, -[p - p_b]_x R]`` (the free
        flyer's velocity is in the base frame); ``G`` (N+1, 2nv) gains ``dt w_s J^T r``."""
        targets = self.targets[: X.shape[0] - 1]
        air = ~np.isnan(targets[:, :, 0])
        knots = np.flatnonzero(air.any(axis=1))
        if knots.size == 0:
            return 0.0
        ik, nq = self._legs, self.robot.nq
        R, p = ik.base_placements(X[knots, :nq])
        feet, Jl = ik.kinematics(X[knots, 7:nq], (R, p), jacobians=G is not None)
        r = np.where(air[knots][:, :, None], feet - targets[knots], 0.0)  # (K, L, 3), 0 on the ground
        J = 0.5 * dt * self.w_swing * float(np.einsum("kli,kli->", r, r))
        if G is not None:
            w = dt * self.w_swing
            # base: R^T r and R^T ((p - p_b) x r); legs: J_leg^T r
            rsum = r.sum(axis=1)
            moment = cross(feet - p[:, None, :], r).sum(axis=1)
            G[knots, 0:3] += w * np.einsum("kji,kj->ki", R, rsum)
            G[knots, 3:6] += w * np.einsum("kji,kj->ki", R, moment)
            G[knots[:, None, None], ik.tangent] += w * np.einsum("klij,kli->klj", Jl, r)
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
        N = U.shape[0]
        down = self.schedule.down[:N]
        F = self.disc.trajectory_forces(X, U)
        pen, _ = self._force_penalty(F)
        pen = np.where(down, pen, 0.0)
        J = dt * float(pen.sum())
        if G is not None and J > 0:
            knots = np.flatnonzero(pen.any(axis=1))
            jac = self.disc.trajectory_force_jacobians(X, U, knots)
            # the penalty's gradient at every charged knot's stance forces at once
            g = self._force_penalty(np.concatenate([lam for lam, *_ in jac]).reshape(-1, 3))[1].reshape(-1)
            at = 0
            for k, (lam, dx, du, _) in zip(knots, jac):
                gk = g[at : at + lam.size]
                at += lam.size
                G[k] += dt * (gk @ dx)
                Gu[k] += dt * (gk @ du)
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
                       f"friction cone (mu {self.weights.mu}) or below {self.weights.f_min:.0%} of a foot's load; "
                       "the terminal cost P = terminal x Q, 10 standing and 1 in a gait (its horizon ends at any "
                       "phase, often mid-swing, where ten times the swing legs' rate errors outweighed the whole "
                       "horizon)",
                "terminal": self.weights.terminal}
