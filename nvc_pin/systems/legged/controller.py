"""NVC on a legged robot: the contact-scheduled problem, the pre-stabilised rollout, and the clock.

:func:`make_legged_controller` builds, from a :class:`~nvc_pin.systems.legged.robots.LeggedRobot`
and a task, the whole controller on the library's own machinery: a
:class:`~nvc_pin.ocp.problem.ControlProblem` on the contact schedule
(:class:`~nvc_pin.systems.legged.discretization.ScheduledContactEuler`) with the legged cost, and
:class:`~nvc_pin.control.nvc.NVC` (eq. (8), Algorithm I) on the feedback rollout. The only legged
part of the loop is :class:`LeggedNVC`: before each update it samples the gait from the control
step's time, anchors the feet on the ground where they are, moves the cost's references, and holds
the rollout's feedback around the reference (gains along it,
:meth:`FeedbackRollout.track <nvc_pin.control.feedback_rollout.FeedbackRollout.track>`): the plan
``v`` is then a feedforward on top of a stabilising stance controller, which eq. (8) improves.
Around the last plan instead (the cart-pole's rule), the horizon's tail drifts and ``J`` grows
without bound even on the model itself.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ...control.nvc import NVC
from ...control.status import UpdateStatus
from ...exceptions import InvalidParameter
from ...ocp.problem import ControlProblem
from .compiled import make_contact_euler
from .contact import ContactModes
from .cost import LeggedCost, LeggedWeights
from .gait import GAITS, HorizonSchedule, make_gait
from .robots import LeggedRobot

TASKS = GAITS
#: horizons whose feedback gains a controller keeps (a trot's period of 0.5 s in 10 ms steps has 50)
GAIN_MEMO = 64


@dataclass(frozen=True)
class LeggedSettings:
    """The legged controller's settings (defaults chosen for a 50 Hz loop).

    Attributes:
        horizon: ``T`` [s]; dt: step of the controller's model [s].
        update_every: model steps per control update: the update period is ``update_every * dt``
            (between updates the plant follows the plan's steps with their gains).
        gamma, iterations, R: NVC's eq. (8) and Algorithm I (``alpha_d = -gamma J``, iterations per
            update, update metric); step_memory, grow_ratio, first_step: the line search's start
            (:class:`~nvc_pin.control.nvc.NVC`): with ``step_memory`` it starts at the last accepted
            step, one step longer when that one achieved ``grow_ratio`` of its predicted decrease.
        feedback_weight: the gains' control weight, as a multiple of the cost's ``R_u``.
        kp, kd: Baumgarte gains of the model's contacts [1/s^2], [1/s].
        period, double, height: the trot's period [s], all-feet fraction and swing apex [m].
        speed: commanded forward speed [m/s] (trot), reached linearly over ``ramp`` [s].
        late_landing: a foot due on the ground that the measured state shows above it stays in the
            air in the model until it can land (:meth:`ScheduledContactEuler.start
            <nvc_pin.systems.legged.discretization.ScheduledContactEuler.start>`).
        early_landing: a foot in the second half of its swing that the measured state shows on the
            ground stays on it in the model until the gait lands it (the same method).
    """

    horizon: float = 0.5
    dt: float = 0.02
    update_every: int = 1
    gamma: float = 1.0
    iterations: int = 1
    R: float = 1.0
    step_memory: bool = False
    grow_ratio: float = 0.0
    first_step: str = "interpolate"
    feedback_weight: float = 1.0
    kp: float = 100.0
    kd: float = 20.0
    period: float = 0.5
    double: float = 0.1
    height: float = 0.05
    speed: float = 0.0
    ramp: float = 1.0
    late_landing: bool = False
    early_landing: bool = False

    def with_(self, **kw) -> LeggedSettings:
        return replace(self, **kw)

    def describe(self) -> dict:
        return asdict(self)


class LeggedNVC(NVC):
    """:class:`~nvc_pin.control.nvc.NVC` whose problem is on a gait's clock (see the module).

    The reference's step Jacobians are computed once per contact mode (with or without a touchdown):
    the reference is the standing posture carried along the ground, and the dynamics in the base's
    tangent space do not change with the base's horizontal position or heading, so every step of one
    mode has the same linearisation (up to the Baumgarte anchors' offsets). The gains are a choice
    of the rollout; the gradient of ``J`` uses the rollout's own exact Jacobians whatever they are.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._reference_memo: dict = {}
        self._gains_memo: dict = {}  # the feedback gains per horizon of modes and reference torques
        #: the :class:`LeggedSettings` it was made with (set by :func:`make_legged_controller`)
        self.legged_settings: LeggedSettings | None = None
        #: model steps per update (:attr:`period`)
        self.update_every = 1
        #: updates whose rollout diverged, after which the plan fell back to the reference's torques
        self.fallbacks = 0

    @property
    def period(self) -> float:
        """Time between two updates [s]: ``update_every`` model steps."""
        return self.update_every * self.problem.dt

    @property
    def steps_per_update(self) -> int:
        """Model steps per update: :attr:`update_every` (the torque law between updates spans them)."""
        return self.update_every

    def __call__(self, t: float, x):
        x = np.asarray(x, dtype=float)
        if self.started:  # the base class shifts once; an update every m steps shifts m times
            for _ in range(self.update_every - 1):
                self.shift()
        disc = self.problem.discretization
        disc.start(t, x)
        cost = self.problem.cost_model
        cost.start(x)
        if self.feedback is None:
            return super().__call__(t, x)
        self.track_reference()
        with np.errstate(all="ignore"):  # a rollout that diverges is J = inf (handled below), not a warning
            v0 = super().__call__(t, x)
        if self.last_info.status == UpdateStatus.NONFINITE:
            # the model's rollout from here diverged (a foot the schedule holds has slipped or lifted in
            # the plant): no gradient to trust, so the plan falls back to the reference's torques and
            # the rollout's feedback around the reference acts alone (a stance LQR)
            self.plan[:] = np.clip(cost.U_ref, self.u_min, self.u_max)
            self.fallbacks += 1
            v0 = self.plan[0].copy()
        self.last_control = self.feedback.first_control(x, v0)
        return self.last_control.copy()

    def track_reference(self) -> None:
        """Hold the rollout's feedback around the cost's reference, with the Riccati gains along the
        reference's step Jacobians (:meth:`reference_jacobians`). The gains are a function of the
        horizon's contact modes and reference torques alone (the Jacobians are kept per mode, the
        weights are constant), so a gait, whose horizons repeat every period, computes each phase's
        gains once and reuses them bit for bit (:data:`GAIN_MEMO` horizons kept); a stand, whose
        reference torques follow the feet, computes them every update."""
        cost, sched, N = self.problem.cost_model, self.problem.discretization.schedule, self.problem.N
        key = (tuple(sched.keys[:N]), sched.touchdown[:N].tobytes(), cost.U_ref.tobytes())
        K = self._gains_memo.get(key)
        if K is None:
            self.feedback.track(cost.X_ref, cost.U_ref, *self.reference_jacobians())
            if len(self._gains_memo) >= GAIN_MEMO:
                self._gains_memo.pop(next(iter(self._gains_memo)))
            self._gains_memo[key] = self.feedback.K.copy()
        else:
            self.feedback.hold(cost.X_ref, K)

    def reference_jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        """The step Jacobians ``(Fx, Fu)`` (N, 2nv, 2nv), (N, 2nv, nu) at the cost's reference
        ``(X_ref[k], U_ref[k])``, each in its step's contact mode: the linearisation the feedback
        gains stabilise."""
        disc, cost = self.problem.discretization, self.problem.cost_model
        N, n, nu = self.problem.N, self.problem.robot.ndx, self.problem.robot.nu
        Fx, Fu = np.empty((N, n, n)), np.empty((N, n, nu))
        sched = disc.schedule
        for k in range(N):
            key = (tuple(sched.down[k]), bool(sched.touchdown[k]))
            jac = self._reference_memo.get(key)
            if jac is None:
                jac = self._reference_memo[key] = disc.step_jacobians_at(k, cost.X_ref[k], cost.U_ref[k])[1:]
            Fx[k], Fu[k] = jac
        return Fx, Fu


def make_legged_controller(legged: LeggedRobot, task: str = "stand", settings: LeggedSettings | None = None,
                           weights: LeggedWeights | None = None, backend: str = "auto") -> LeggedNVC:
    """NVC for ``task`` (``"stand"`` or ``"trot"``) on ``legged``.

    Raises:
        InvalidParameter: an unknown task, or settings out of range.
    """
    if task not in TASKS:
        raise InvalidParameter("task", task, f"one of {list(TASKS)}")
    s = settings or LeggedSettings()
    if not (isinstance(s.update_every, int) and 1 <= s.update_every < round(s.horizon / s.dt)):
        raise InvalidParameter("update_every", s.update_every, "a whole number of steps >= 1, shorter than the horizon")
    robot = legged.robot
    gait = make_gait(task, len(legged.feet), period=s.period, double=s.double, height=s.height)
    N = int(round(s.horizon / s.dt))
    schedule = HorizonSchedule(gait, N, s.dt)
    modes = ContactModes(robot.model, robot.actuation, legged.foot_ids, s.kp, s.kd)
    disc = make_contact_euler(robot, s.dt, modes, schedule, backend)
    disc.ground = legged.foot_height
    disc.late_landing = s.late_landing
    disc.early_landing = s.early_landing
    cost = LeggedCost(legged, disc, weights, speed=s.speed if task == "trot" else 0.0, ramp=s.ramp)
    problem = ControlProblem(robot, cost, s.horizon, s.dt, discretization=disc)
    W = s.feedback_weight * np.diag(cost.R_u)
    controller = LeggedNVC(problem, gamma=s.gamma, R=s.R, iterations=s.iterations, rollout="feedback",
                           step_memory=s.step_memory, grow_ratio=s.grow_ratio,
                           first_step=s.first_step,
                           feedback_weight=W, U_init=cost.U_ref, backend=backend)
    controller.legged_settings = s
    controller.update_every = s.update_every
    return controller
