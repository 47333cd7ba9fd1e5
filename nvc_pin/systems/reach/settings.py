"""What :func:`~nvc_pin.systems.reach.problem.reach_problem` chooses with, and what it chose.

The module constants are the parameters of the choices (see :mod:`~nvc_pin.systems.reach.problem`
for the reasoning); :class:`ReachSettings` records one reach's choices and says them in words.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ...control.nvc_settings import NVCSettings

#: Target closed-loop natural frequency [rad/s], before the effort limits lower it.
BANDWIDTH = 4.0
#: Share of (effort limit - gravity torque) the move's acceleration may take.
EFFORT_SHARE = 0.5
#: Candidate control periods [s], largest first (whole multiples of MuJoCo's 1 ms step).
STEP_CHOICES = (0.01, 0.005, 0.004, 0.002, 0.001)
#: Largest ``omega_fast dt`` (about 45 steps per period of the fastest mode; see the module).
STEP_RESOLUTION = 0.14
#: Horizon bounds [s].
HORIZON_MIN, HORIZON_MAX = 0.25, 0.5
#: Closed-loop time constants ``1 / omega`` the horizon spans.
HORIZON_SPAN = 2.0
#: Rollout gains' weight over the control cost's (the cart-pole's robust ratio, 20 / 0.2).
FEEDBACK_FACTOR = 100.0
#: Eq. (8)'s metric ``R`` over the control cost's ``R_u`` (1e-3 needed twice the line-search evaluations).
METRIC_SCALE = 1.0
#: The soft wall at the position limits over the position weight.
LIMIT_FACTOR = 1e4
#: NVC's settings of a reach before the weights set ``R`` and ``feedback_weight``: eq. (8) and
#: Algorithm I on the pre-stabilised rollout, ``gamma = 0.1``, ``k = 0.5``, 3 iterations, up to 25
#: halvings, the gains new every 10 control steps.
REACH_NVC = NVCSettings(gamma=0.1, k=0.5, iterations=3, max_backtracks=25, rollout="feedback", gain_every=10)


@dataclass(frozen=True)
class ReachSettings:
    """The settings :func:`reach_problem` chose (see the module for why); :meth:`describe` says it in words.

    Attributes:
        dt: control period = step of NVC's semi-implicit Euler model [s].
        horizon: ``T`` [s].
        bandwidth: closed-loop natural frequency ``omega`` [rad/s].
        bandwidth_limit: what lowered ``omega`` below :data:`BANDWIDTH` (``""``: nothing).
        fastest_mode: ``omega_fast`` [rad/s]; fastest_where: the linearisation that gave it.
        q_weight, v_weight: running weights on position [1/(rad^2 s)] and velocity [s/rad^2]
            errors (prismatic joints per :data:`~.postures.PRISMATIC_SCALE` m).
        accel_weight: ``r`` of ``R_u = r A_u`` [s^3/rad^2]; feedback_factor, metric_scale,
            limit_weight: see :data:`FEEDBACK_FACTOR`, :data:`METRIC_SCALE`, :data:`LIMIT_FACTOR`.
        nvc: NVC's settings (:class:`~nvc_pin.control.nvc_settings.NVCSettings`): :data:`REACH_NVC`
            with ``R = metric_scale R_u`` and ``feedback_weight = feedback_factor r diag(A_u)``.
        u_max: input limits (nu,) [N m or N]; u_goal, u_start: gravity torques at the goal and start.
        generated: the discretization's generated step (``"auto"``, ``True`` or ``False``).
        given: the settings the caller gave instead of the defaults (``"dt"``, ``"horizon"``,
            ``"bandwidth"``, ``"u_max"``).
    """

    dt: float
    horizon: float
    bandwidth: float
    bandwidth_limit: str
    fastest_mode: float
    fastest_where: str
    q_weight: float
    v_weight: float
    accel_weight: float
    feedback_factor: float
    metric_scale: float
    limit_weight: float
    nvc: NVCSettings
    u_max: tuple[float, ...]
    u_goal: tuple[float, ...]
    u_start: tuple[float, ...]
    generated: bool | str
    given: tuple[str, ...] = ()

    @property
    def steps(self) -> int:
        """``N = T / dt``."""
        return int(round(self.horizon / self.dt))

    def as_dict(self) -> dict:
        """JSON-ready settings, NVC's under ``"nvc"`` (:meth:`NVCSettings.as_dict`: ``R`` a nested list)."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "nvc"}
        for key in ("u_max", "u_goal", "u_start", "given"):
            d[key] = list(d[key])
        d["nvc"] = self.nvc.as_dict()
        return d

    def describe(self) -> str:
        """What was chosen and why, one line per choice."""
        nvc = self.nvc
        lim = f", lowered by {self.bandwidth_limit}" if self.bandwidth_limit else ""
        if "bandwidth" in self.given:
            lim = " (given)"
        step = (f"dt = {self.dt * 1e3:g} ms (given; the fastest mode is {self.fastest_mode:.3g} rad/s, "
                f"omega_fast dt = {self.fastest_mode * self.dt:.3g})" if "dt" in self.given else
                f"dt = {self.dt * 1e3:g} ms: fastest mode {self.fastest_mode:.3g} rad/s ({self.fastest_where}); the "
                f"largest of {[round(s * 1e3, 3) for s in STEP_CHOICES]} ms with omega_fast dt <= {STEP_RESOLUTION:g}")
        horizon = ("(given)" if "horizon" in self.given else
                   f"= {HORIZON_SPAN:g} / omega within [{HORIZON_MIN:g}, {HORIZON_MAX:g}] s")
        return "\n".join([
            f"bandwidth omega = {self.bandwidth:.3g} rad/s{lim}: Q = diag({self.q_weight:g} on positions, "
            f"{self.v_weight:.3g} on velocities), R_u = r A_u on u - u_goal, r = q / omega^4 = {self.accel_weight:.3g}, "
            "A_u = (M^-1 B)^T (M^-1 B): torques priced as the accelerations they cause, every joint critically damped "
            "at omega",
            step,
            f"horizon T = {self.horizon:g} s ({self.steps} steps) {horizon}; terminal weight P = the discrete LQR "
            "cost-to-go at the goal, whose step each shift appends when it adds less to J than NVC's copy of the last step",
            f"NVC: {nvc.rollout} rollout (gains weight {self.feedback_factor:g} r diag(A_u), new every {nvc.gain_every} "
            f"steps), R = {self.metric_scale:g} R_u, gamma = {nvc.gamma:g}, k = {nvc.k:g}, {nvc.iterations} "
            f"iterations, up to {nvc.max_backtracks} halvings; a soft wall at the position limits (weight "
            f"{self.limit_weight:g})",
            f"limits |u| <= {np.round(self.u_max, 3).tolist()}{' (given)' if 'u_max' in self.given else ''}; gravity "
            "torque at the goal "
            f"{np.round(self.u_goal, 3).tolist()}",
        ])
