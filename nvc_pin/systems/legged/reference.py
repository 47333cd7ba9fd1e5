"""The reference a legged task's cost and feedback follow: :class:`TaskReference`.

For each horizon (:meth:`TaskReference.start`, from the measured state at the schedule's ``t0``):

* standing: the base at its standing height and level, its heading that of the feet (front centre
  minus hind centre), over their centroid; each leg's joints by inverse kinematics onto its foot
  where it is; the torques the gravity compensation of that posture. After a push that slid a foot,
  the posture asked for is one the robot can reach on its feet;
* a gait: the base carried from the measured position at the commanded speed (ramped from the
  gait's start) along the commanded heading, at the standing height, level; swing feet on a height
  bump (:func:`~nvc_pin.systems.legged.gait.swing_height`), moving in the plane from where they lifted
  off, at rest at both ends (:func:`~nvc_pin.systems.legged.gait.swing_progress`), to where the standing pose under
  the reference base at touchdown puts them, moved on by half a stance at the commanded speed, plus
  ``sqrt(h / g)`` times the base's horizontal velocity error (Raibert's foot placement); stance feet
  where they stand or landed; every leg by inverse kinematics onto its foot
  (:class:`~nvc_pin.systems.legged.legs.LegIK`), joint rates by differences; torques the gravity
  compensation of each step's contact set at the standing posture.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .contact import ContactModes
from .gait import HorizonSchedule, swing_height, swing_progress
from .legs import LegIK
from .robots import LeggedRobot

#: foot-position tolerance of the reference's inverse kinematics [m]
IK_TOL = 1e-5


class TaskReference:
    """The references of a legged task on a horizon (see the module).

    Args:
        legged: the robot; modes: its contact dynamics (the gravity compensation); schedule: the
            horizon's contact schedule (shared with the discretization).
        speed: commanded forward speed [m/s], reached linearly over ``ramp`` [s] from the gait's start.

    Attributes (after :meth:`start`):
        X_ref: reference states (N+1, nx); U_ref: reference torques (N, nu);
        targets: swing-foot targets (N+1, nfeet, 3) [m], NaN for a foot on the ground;
        heading: the commanded heading [rad] (``None`` until the first start: then its yaw);
        raibert: the foot-placement gain [s], ``sqrt(standing height / g)``.
    """

    def __init__(self, legged: LeggedRobot, modes: ContactModes, schedule: HorizonSchedule, speed: float = 0.0,
                 ramp: float = 1.0):
        self.legged, self.robot, self.modes, self.schedule = legged, legged.robot, modes, schedule
        self.speed, self.ramp = float(speed), float(ramp)
        model = self.robot.model
        self.ik = LegIK(model, legged.foot_ids)
        self.heading: float | None = None
        self.raibert = float(np.sqrt(legged.x_stand[2] / np.linalg.norm(model.gravity.linear)))
        self._ik_start: np.ndarray | None = None  # the standing reference's last joints
        self._ik_prev: tuple[float, np.ndarray] | None = None  # a gait reference's (t0, joints per step)
        q0 = legged.x_stand[: model.nq]
        self._data = model.createData()
        self._stand_feet = legged.foot_positions(q0, self._data) - q0[:3]  # offsets from the base [m]
        #: where each foot last stood (its lift-off point while it swings) [m, world]
        self._footholds = legged.foot_positions(q0, self._data)
        self._footholds[:, 2] = legged.foot_height
        axis = self._stand_feet[:2].mean(axis=0) - self._stand_feet[2:].mean(axis=0)
        self._stand_yaw = float(np.arctan2(axis[1], axis[0]))  # the feet's heading when standing
        self._u_ref: dict[tuple[bool, ...], np.ndarray] = {}
        #: the gravity compensation standing on every foot (nu,) [N m]
        self.u_stand = self._mode_torques((True,) * len(legged.feet))

    def _mode_torques(self, down) -> np.ndarray:
        key = tuple(bool(d) for d in down)
        if key not in self._u_ref:
            q0 = self.legged.x_stand[: self.robot.nq]
            self._u_ref[key] = self.modes.gravity_torques(q0, key)[0] if any(key) else np.zeros(self.robot.nu)
        return self._u_ref[key]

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
        """The references of the horizon that starts at ``x0`` (nq+nv,) at the schedule's ``t0`` (see
        the module): :attr:`X_ref`, :attr:`U_ref` and :attr:`targets`."""
        s, model = self.schedule, self.robot.model
        N, dt, nq = s.N, s.dt, model.nq
        if self.heading is None:  # the commanded heading: the first state's, held from then on
            self.heading = _yaw(x0[3:7])
        Rz = pin.utils.rpyToMatrix(0.0, 0.0, self.heading)
        X = np.tile(self.legged.x_stand, (N + 1, 1))
        t = dt * np.arange(N + 1)
        X[:, 0:2] = x0[0:2] + np.outer(self.travelled(s.t0, t), Rz[:2, 0])
        X[:, 3:7] = pin.Quaternion(Rz).coeffs()
        X[:, nq] = self.commanded_speed(s.t0 + t)  # base-frame forward velocity
        self.U_ref = np.array([self._u_ref.get(key) if key in self._u_ref else self._mode_torques(key)
                               for key in s.keys[:N]])
        if np.isfinite(s.gait.period) and np.any(s.phase >= 0):
            self._gait(x0, X, t, Rz)
        else:  # standing: the base above its feet, the legs reaching them
            self._stand_on_feet(x0, X)

    def _gait(self, x0: np.ndarray, X: np.ndarray, t: np.ndarray, Rz: np.ndarray) -> None:
        """A gait's foot targets and legs (see the module) on the base reference ``X`` (written)."""
        s, nq = self.schedule, self.robot.nq
        N, dt = s.N, s.dt
        heading = Rz[:, 0]
        T = np.full((N + 1, len(self.legged.feet), 3), np.nan)
        period, swing = s.gait.period, s.gait.swing
        stance_time = (1.0 - swing) * period
        # where each foot is: on the ground where it stands at x0, then where it touches down
        feet = self.legged.foot_positions(x0[:nq], self._data)
        feet[:, 2] = self.legged.foot_height
        # Raibert's correction: a base moving faster than commanded steps further, by sqrt(h / g) per m/s
        R0 = pin.Quaternion(x0[3:7]).toRotationMatrix()
        v_err = (R0 @ x0[nq : nq + 3])[:2] - heading[:2] * float(self.commanded_speed(s.t0))
        correction = self.raibert * v_err
        # the swing targets, every (knot, foot) in the air at once
        air = s.phase >= 0
        kk, ii = np.nonzero(air)
        ph = s.phase[kk, ii]
        t_td = t[kk] + (1.0 - ph) * swing * period
        along = self.travelled(s.t0, t_td) + 0.5 * stance_time * self.commanded_speed(s.t0 + t_td)
        offsets = (self._stand_feet @ Rz.T)[:, :2]  # the standing feet around the base, turned [m]
        landing = np.full_like(T, np.nan)  # where each (knot, foot) in the air will land
        landing[kk, ii, :2] = x0[0:2] + heading[:2] * along[:, None] + offsets[ii] + correction
        # a foot on the ground stands where it last landed, else where it is at x0
        knots, each = np.arange(N + 1)[:, None], np.arange(T.shape[1])
        last = np.maximum.accumulate(np.where(air, knots, -1), axis=0)
        stand = np.where((last >= 0)[:, :, None], landing[np.maximum(last, 0), each], feet)
        # a swing moves in the plane from where the foot stood before it to its landing point, leaving
        # and arriving at rest (swing_progress); a swing under way at x0 left where the foot last stood
        self._footholds[~air[0]] = feet[~air[0]]
        before = np.maximum.accumulate(np.where(~air, knots, -1), axis=0)
        lift = np.where((before >= 0)[:, :, None], stand[np.maximum(before, 0), each], self._footholds[None])
        T[kk, ii, :2] = lift[kk, ii, :2] + swing_progress(ph)[:, None] * (landing[kk, ii, :2] - lift[kk, ii, :2])
        T[kk, ii, 2] = self.legged.foot_height + swing_height(ph, s.gait.height)
        goal = np.where(air[:, :, None], T, stand)
        goal[:, :, 2] = np.where(air, T[:, :, 2], self.legged.foot_height)
        # every leg on its foot's point (stance) or target (swing), in the base's frame
        height = self.legged.x_stand[2]
        base = np.column_stack([X[:, 0], X[:, 1], np.full(N + 1, height)])
        rel = (goal - base[:, None, :]) @ Rz
        joints = self._gait_joints(rel)
        X[:, 7:nq] = joints
        self._ik_prev = (s.t0, joints)
        X[:-1, nq + 6 :] = np.diff(X[:, 7:nq], axis=0) / dt  # the joints' rates along the reference
        X[-1, nq + 6 :] = X[-2, nq + 6 :]
        self.X_ref = X
        self.targets = T

    def _gait_joints(self, rel: np.ndarray) -> np.ndarray:
        """The legs' joints (N+1, nq - 7) that put the feet at ``rel`` (N+1, nfeet, 3) [m, base frame].

        Warm starts: the last reference's joints at the same time (a receding horizon moves on by a
        step or two; on go1's trot a knot then takes one or two Gauss-Newton steps), a knot outside
        the last horizon from its nearest knot, all knots solved in one batch
        (:meth:`LegIK.solve_batch <nvc_pin.systems.legged.legs.LegIK.solve_batch>`). Without a last
        reference (the first call) knot by knot, each from the knot before (the first from the
        standing posture)."""
        s, nq = self.schedule, self.robot.nq
        N = s.N
        prev = self._ik_prev
        if prev is not None:
            shift = int(round((s.t0 - prev[0]) / s.dt))
            same = np.clip(np.arange(N + 1) + shift, 0, N)
            return self.ik.solve_batch(prev[1][same], rel, tol=IK_TOL)
        joints = np.empty((N + 1, nq - 7))
        warm = self.legged.x_stand[7:nq]
        for k in range(N + 1):
            warm = joints[k] = self.ik.solve_batch(warm[None], rel[k : k + 1], tol=IK_TOL)[0]
        return joints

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
        self.U_ref[:] = self.modes.gravity_torques(X[0, :nq], (True,) * nf)[0]
        self.X_ref = X
        # a foot late to land (ScheduledContactEuler.late_landing) aims at the ground below it
        T = np.full((X.shape[0], nf, 3), np.nan)
        late = self.schedule.phase >= 0
        below = np.column_stack([feet[:, :2], np.full(nf, self.legged.foot_height)])
        T[late] = np.broadcast_to(below, T.shape)[late]
        self.targets = T


def _yaw(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
