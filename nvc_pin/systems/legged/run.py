"""The closed loop of a legged robot: NVC every control period, its feedback law between updates.

Every control period ``ts`` (the controller's :attr:`~nvc_pin.systems.legged.controller.LeggedNVC.period`,
``m`` model steps of ``dt``) the controller updates its plan from the plant's state; in between, at the
plant's step (1 kHz), the torques follow the rollout's own law

.. math::  u(t) = \\mathrm{sat}(v_j + K_j (x(t) \\ominus \\bar x(t))),\\qquad j = \\lfloor (t - t_0) / dt \\rfloor < m,

with ``xbar(t)`` interpolated on the manifold between the nominal's states ``j`` and ``j + 1``
(``pin.interpolate``): the controller's :meth:`~nvc_pin.control.nvc.NVC.between_updates`
(:class:`~nvc_pin.control.torque_law.FeedbackTorque`) at every plant step.
``torque_rate=False`` holds the period's first control instead (zero-order hold). Pushes are
horizontal forces on the base over a time window. A run stops when the robot falls: the base
touches the ground, drops below half its standing height, or tilts beyond 60 degrees.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ...control.torque_law import HeldTorque
from ...exceptions import InvalidParameter
from .controller import LeggedNVC
from .robots import LeggedRobot

#: tilt [rad] beyond which the robot has fallen
FALL_TILT = np.deg2rad(60.0)


@dataclass(frozen=True)
class Push:
    """A horizontal force ``force`` (3,) [N, world frame] on the base from ``time`` [s] for ``duration`` [s]."""

    time: float
    force: tuple[float, float, float]
    duration: float = 0.1

    def active(self, t: float) -> bool:
        return self.time <= t + 1e-9 < self.time + self.duration


@dataclass
class LeggedRun:
    """A legged run's record.

    Attributes:
        t: control times (K+1,) [s]; X: plant states (K+1, nx); U: first control of each period (K, nu);
        feet: foot positions (K+1, nfeet, 3) [m]; forces: foot contact forces at the end of each period
        (K, nfeet, 3) [N]; targets: each update's foot targets (K, nfeet, 3) [m] (a swing foot's
        next target, a stance foot's anchor); compute: controller time per update (K,) [s];
        status: ``"ok"`` or ``"fell"``; fell_at: time of the fall [s] or ``None``.
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    feet: np.ndarray
    forces: np.ndarray
    targets: np.ndarray
    compute: np.ndarray
    status: str
    fell_at: float | None
    pushes: list[Push] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    @property
    def fell(self) -> bool:
        return self.status == "fell"

    def mean_speed(self, after: float = 2.0) -> float:
        """Mean forward (world x) base speed after ``after`` seconds [m/s]."""
        i = int(np.searchsorted(self.t, after))
        if i >= len(self.t) - 1:
            return float("nan")
        return float((self.X[-1, 0] - self.X[i, 0]) / (self.t[-1] - self.t[i]))

    def rest_errors(self, legged: LeggedRobot, window: float = 1.0) -> dict:
        """Over the last ``window`` seconds: the largest base-height error [m] and tilt [deg] against
        the standing state, and the largest horizontal foot slide from its start [m]."""
        i = max(0, len(self.t) - 1 - int(round(window / (self.t[1] - self.t[0]))))
        h = np.abs(self.X[i:, 2] - legged.x_stand[2])
        tilt = [np.degrees(_tilt(q)) for q in self.X[i:, 3:7]]
        slide = np.linalg.norm(self.feet[:, :, :2] - self.feet[0, :, :2], axis=2)
        return {"height": float(h.max()), "tilt": float(max(tilt)), "slide": float(slide.max())}


def _tilt(quat_xyzw: np.ndarray) -> float:
    """Angle [rad] between the base's z axis and the world's."""
    R = pin.Quaternion(np.asarray(quat_xyzw)).toRotationMatrix()
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


def fallen(legged: LeggedRobot, x: np.ndarray, plant) -> bool:
    """Whether the base is on the ground, below half its standing height, or tilted beyond 60 degrees."""
    return bool(plant.base_on_ground() or x[2] < 0.5 * legged.x_stand[2] or _tilt(x[3:7]) > FALL_TILT
                or not np.isfinite(x).all())


def run_legged(legged: LeggedRobot, controller: LeggedNVC, plant, duration: float, *, x0=None,
               pushes=(), torque_rate: bool = True, callback=None) -> LeggedRun:
    """Drive ``plant`` with ``controller`` for ``duration`` [s] from ``x0`` (default the standing state).

    Args:
        pushes: :class:`Push` es on the base.
        torque_rate: the feedback law between updates at the plant's step (default), else zero-order hold.
        callback: ``callback(i, t, x)`` after each period (a live view).
    """
    ts, m = controller.period, controller.update_every
    if abs(plant.ts - ts) > 1e-12:
        raise InvalidParameter("plant.ts", plant.ts, f"the controller's period {ts} s")
    if plant.nstep % m:
        raise InvalidParameter("plant.nstep", plant.nstep, f"a multiple of the {m} model steps per update")
    if not (np.isfinite(duration) and duration > 0):
        raise InvalidParameter("duration", duration, "a positive duration [s]")
    K = int(round(duration / ts))
    x = (legged.x_stand if x0 is None else legged.robot.validate_state(x0)).copy()
    plant.reset(x)
    robot = legged.robot
    nf = len(legged.feet)
    X = np.full((K + 1, robot.nx), np.nan)
    U = np.full((K, robot.nu), np.nan)
    feet = np.full((K + 1, nf, 3), np.nan)
    forces = np.full((K, nf, 3), np.nan)
    targets = np.full((K, nf, 3), np.nan)
    compute = np.full(K, np.nan)
    cost, modes = controller.problem.cost_model, controller.problem.discretization.modes
    X[0], feet[0] = x, plant.foot_positions()
    pushes = list(pushes)
    status, fell_at = "ok", None
    steps = K
    for i in range(K):
        t = i * ts
        c0 = time.perf_counter()
        u0 = controller(t, x)
        compute[i] = time.perf_counter() - c0
        U[i] = u0
        swing = cost.targets[1]
        targets[i] = np.where(np.isnan(swing), modes.anchors, swing)
        plant.set_base_force(_push_force(pushes, t))
        law = controller.between_updates(plant.nstep) if torque_rate else HeldTorque(u0)
        x = plant.step_with(law)
        X[i + 1], feet[i + 1], forces[i] = x, plant.foot_positions(), plant.foot_forces()
        if callback is not None:
            callback(i, t + ts, x)
        if fallen(legged, x, plant):
            status, fell_at, steps = "fell", t + ts, i + 1
            break
    s = slice(0, steps + 1)
    return LeggedRun(ts * np.arange(steps + 1), X[s], U[:steps], feet[s], forces[:steps], targets[:steps],
                     compute[:steps], status, fell_at, pushes, {"plant": plant.describe(), "torque_rate": torque_rate})


def _push_force(pushes: list[Push], t: float) -> np.ndarray | None:
    """The sum of the pushes active at ``t`` (3,) [N], ``None`` when none is."""
    active = [np.asarray(p.force, dtype=float) for p in pushes if p.active(t)]
    return np.sum(active, axis=0) if active else None
