"""The quadrupeds' contact quantities (:mod:`nvc_pin.systems.legged`): stance, touchdown, the scheduled
step, and the gradients of a trot horizon through a touchdown.

Each group of rows (``only`` of :func:`~nvc_pin.checks.check_derivatives`):

* ``contact``: :meth:`ContactModes.derivatives <nvc_pin.systems.legged.contact.ContactModes.derivatives>`'
  ``da/dq`` [1/s^2], ``da/dv`` [1/s], ``da/dtau`` [1/(kg or kg m^2)] and ``dlambda/dq`` [N/m or N/rad],
  ``dlambda/dv`` [N s/m], ``dlambda/dtau`` [N/(N or N m)], against central differences of the stance
  solve's ``a`` and ``lambda`` in ``(q, v, tau)`` (``tau`` (nv,), the base's generalised force too),
  for all four feet down and for the diagonal pair front left + hind right, with the controller's
  Baumgarte gains (:class:`~nvc_pin.systems.legged.controller.LeggedSettings`' ``kp``, ``kd``) and
  every anchor :data:`ANCHOR_OFFSET` off its foot, so that ``K_p`` acts;
* ``impulse``: :meth:`~nvc_pin.systems.legged.contact.ContactModes.impulse_derivatives`' ``dv+/dq``
  [1/s], ``dv+/dv-`` [1], for a touchdown of the same two contact sets (the trot's: a pair lands
  while the other stands; and the pair alone);
* ``legged-step``: ``F_x``, ``F_u`` of :meth:`ScheduledContactEuler.step_jacobians_at
  <nvc_pin.systems.legged.discretization.ScheduledContactEuler.step_jacobians_at>` at the trot's
  touchdown knot and at a two-feet stance knot, the horizon started (the feet anchored) at another
  state than the one stepped from;
* ``legged-gradient``: ``dJ/dU`` of the trot's :class:`~nvc_pin.ocp.problem.ControlProblem` (the
  discrete adjoint over ``rollout_jacobians`` and ``LeggedCost.total_and_gradients``) over a horizon
  with a swing, a touchdown and a stance, every term of the legged cost active: the state, torque and
  swing-foot terms, and the contact-force terms by a tight friction cone (``mu`` = :data:`MU`);
* ``legged-feedback``: ``dJ/dV`` of the controller's pre-stabilised rollout on the free flyer, held
  around the trot's reference (``FeedbackRollout.track``), the inputs that the feedback drives past
  the torque limits clipped (a note counts them). No input is forced past its limit as on the flat
  robots (:mod:`.feedback`): one step at a joint's limit makes the stiff stance feedback saturate
  on and on and the rollout diverge (``J`` ~ 1e12), where differences mean nothing.

The trot is :func:`~nvc_pin.systems.legged.controller.make_legged_controller`'s on
:data:`STEPS` steps of :data:`DT`, started at the first multiple of ``DT`` whose horizon has its
first touchdown at step ``STEPS // 4`` and a swing before it (:func:`trot_start`). The states are
the robot's standing state with the base turned, the joints moved and velocities, all random.
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..model.manifold import StateManifold
from ..systems.legged import LeggedRobot, LeggedSettings, load_legged, make_legged_controller
from ..systems.legged.contact import ContactModes
from ..systems.legged.controller import LeggedNVC
from ..systems.legged.cost import LeggedWeights
from ..systems.legged.discretization import ScheduledContactEuler
from ..systems.legged.gait import HorizonSchedule
from .fd import PROBE_POINTS, CentralDifference, central_difference, jacobian_noise, rounding_magnitude, tolerance
from .feedback import away_from_kinks
from .gradients import cost_magnitude, gradient_entry
from .names import tangent_names, velocity_names
from .report import DerivativeRow, RowBuilder
from .samples import generator, tangent_sizes
from .steps import StepCheck

#: the trot's steps, step [s], commanded speed [m/s] and friction coefficient (a tight cone: the
#: force terms act)
STEPS = 12
DT = 0.02
SPEED = 0.2
MU = 0.05
#: the anchors' random offset from the feet [m] (per coordinate, standard deviation)
ANCHOR_OFFSET = 0.01
#: the random states' spread: joint and base-orientation offsets [rad] and velocities [rad/s, m/s]
#: of the stance, touchdown (feet moving into the ground), step, gradient and feedback points
SPREAD = {"contact": 0.3, "impulse": 0.5, "step": 0.2, "gradient": 0.1, "feedback": 0.05}
#: the plans' spread around the reference torques, as a fraction of each joint's limit
PLAN_SPREAD = {"contact": 0.3, "step": 0.3, "gradient": 0.1, "feedback": 0.05}
#: a horizon's rollout faster than this [m/s, rad/s] has diverged (the robots' joints reach ~30 rad/s):
#: its differences do not follow the derivative (the Richardson estimate fails, ``J`` ~ 1e11), so
#: its start and plan are drawn again, up to :data:`MAX_DRAWS` times (the last draw is kept)
MAX_SPEED = 100.0
MAX_DRAWS = 10


def legged_rows(
    name: str, groups: set[str], seed: int, states: int, safety: float
) -> tuple[list[DerivativeRow], list[str]]:
    """The rows of ``groups`` (of :data:`~.check.LEGGED_GROUPS`; others are ignored) for the
    quadruped ``name`` of :data:`~nvc_pin.systems.legged.robots.QUADRUPED_FEET`, and notes on what
    they were checked on."""
    legged = load_legged(name)
    settings = LeggedSettings(horizon=STEPS * DT, dt=DT, speed=SPEED)
    robot = legged.robot
    rows: list[DerivativeRow] = []
    notes: list[str] = []
    if "contact" in groups:
        notes.append(f"contact rows: Baumgarte kp {settings.kp:g} 1/s^2, kd {settings.kd:g} 1/s, anchors "
                     f"{ANCHOR_OFFSET:g} m off the feet")  # fmt: skip
    if groups & {"contact", "impulse"}:
        modes = ContactModes(robot.model, robot.actuation, legged.foot_ids, settings.kp, settings.kd)
        if "contact" in groups:
            rows += contact_rows(legged, modes, seed, states, safety)
        if "impulse" in groups:
            rows += impulse_rows(legged, modes, seed, states, safety)
    if groups & {"legged-step", "legged-gradient", "legged-feedback"}:
        trot = Trot.make(legged, settings)
        notes.append(f"legged rows: the trot ({SPEED:g} m/s) of make_legged_controller over {STEPS} steps of "
                     f"{DT:g} s from t0 = {trot.t0:g} s, a touchdown at step {trot.touchdown}, friction cone "
                     f"mu {MU:g}")  # fmt: skip
        if "legged-step" in groups:
            rows += step_rows(trot, seed, states, safety)
        if "legged-gradient" in groups:
            row, active = gradient_row(trot, seed, states, safety)
            rows.append(row)
            notes.append(f"legged-gradient: the contact-force terms act at {active[0]} of {active[1]} stance "
                         "foot-steps")  # fmt: skip
        if "legged-feedback" in groups:
            row, clipped = feedback_row(trot, seed, states, safety)
            rows.append(row)
            notes.append(f"legged-feedback: sat clips {clipped[0]} of {clipped[1]} inputs")
    return rows, notes


def legged_state(legged: LeggedRobot, rng: np.random.Generator, scale: float) -> np.ndarray:
    """The standing state (nq+nv,) with the base turned and the joints moved by ``scale`` N(0, 1) [rad]
    and velocities ``scale`` N(0, 1) [m/s, rad/s]."""
    model = legged.robot.model
    dq = np.zeros(model.nv)
    dq[3:] = scale * rng.normal(size=model.nv - 3)
    q = pin.integrate(model, legged.x_stand[: model.nq], dq)
    return np.concatenate([q, scale * rng.normal(size=model.nv)])


def contact_sets(legged: LeggedRobot) -> list[tuple[str, tuple[bool, ...]]]:
    """``(label, down)``: all four feet, and the diagonal pair front left + hind right."""
    return [("4 feet", (True,) * 4), (f"{legged.feet[0]}, {legged.feet[3]}", (True, False, False, True))]


def _compare(builders: dict, blocks: dict, state: int, value, jacobian, sizes: np.ndarray, outputs: list[str],
             inputs: list[str], safety: float) -> None:  # fmt: skip
    """Compare ``jacobian(dz)`` (m, n) with central differences of ``value(dz)`` (m,), both at the
    point perturbed by ``dz`` in its tangent coordinates; ``blocks``: row key -> (outputs, inputs) slices."""
    zero = np.zeros(sizes.size)
    A, y = jacobian(zero), value(zero)
    fd = central_difference(value, sizes, seed=state)
    E = jacobian_noise(jacobian, sizes, seed=state, points=PROBE_POINTS)  # the contact solves are cheap
    tol = tolerance(fd, rounding_magnitude(np.abs(y), A, sizes), safety, E)
    for key, (r, c) in blocks.items():
        part = CentralDifference(fd.D[r, c], fd.truncation[r, c], fd.h[c], fd.noise[r])
        builders[key].add(state, A[r, c], part, tol[r, c], outputs[r], inputs[c])


def _torque_sizes(legged: LeggedRobot) -> np.ndarray:
    """``diag M`` (nv,) at the standing configuration [kg, kg m^2]: the generalised force that gives
    its coordinate a unit acceleration (the size of a ``tau`` entry, with ``|tau|``)."""
    model = legged.robot.model
    return np.diag(pin.crba(model, model.createData(), legged.x_stand[: model.nq])).copy()


def contact_rows(
    legged: LeggedRobot, modes: ContactModes, seed: int, states: int, safety: float
) -> list[DerivativeRow]:
    """The ``contact`` rows (see the module): ``tau = B (u_g + du)``, ``u_g`` the contact set's
    gravity compensation, ``du`` random."""
    robot = legged.robot
    model, nq, nv, B = robot.model, robot.nq, robot.nv, robot.actuation
    joints = velocity_names(robot)
    inputs = tangent_names(robot) + [f"tau:{j}" for j in joints]
    cols = {"q": slice(0, nv), "v": slice(nv, 2 * nv), "tau": slice(2 * nv, 3 * nv)}
    inertia, sets = _torque_sizes(legged), contact_sets(legged)
    builders = {(label, y, k): RowBuilder(f"contact d{y}/d{k} ({label})", f"d{y}/d{k}")
                for label, _ in sets for y in ("a", "lambda") for k in cols}  # fmt: skip
    for s in range(states):
        rng = generator(seed, "legged contact", s)
        x = legged_state(legged, rng, SPREAD["contact"])
        q, v = x[:nq], x[nq:]
        modes.anchor(q, (True,) * 4)
        modes.anchors += ANCHOR_OFFSET * rng.normal(size=modes.anchors.shape)  # off the feet: K_p acts
        modes.anchor_refresh()
        du = PLAN_SPREAD["contact"] * legged.torque_limit * rng.uniform(-1.0, 1.0, robot.nu)
        for label, down in sets:
            tau = B @ (modes.gravity_torques(q, down)[0] + du)
            feet = [f for f, d in zip(legged.feet, down) if d]
            outputs = [f"a:{j}" for j in joints] + [f"lambda:{f}[{c}]" for f in feet for c in "xyz"]
            rows_of = {"a": slice(0, nv), "lambda": slice(nv, nv + 3 * len(feet))}
            blocks = {(label, y, k): (r, c) for y, r in rows_of.items() for k, c in cols.items()}

            def value(dz, q=q, v=v, tau=tau, down=down):
                a = modes.acceleration(pin.integrate(model, q, dz[:nv]), v + dz[nv : 2 * nv], tau + dz[2 * nv :], down)
                return np.concatenate([a, modes.forces(down)[np.array(down)].ravel()])

            def jacobian(dz, q=q, v=v, tau=tau, down=down):
                d = modes.derivatives(pin.integrate(model, q, dz[:nv]), v + dz[nv : 2 * nv], tau + dz[2 * nv :], down)
                return np.block([[d.da_dq, d.da_dv, d.da_dtau], [d.dlam_dq, d.dlam_dv, d.dlam_dtau]])

            sizes = np.concatenate([tangent_sizes(robot, x), np.maximum(np.abs(tau), inertia)])
            _compare(builders, blocks, s, value, jacobian, sizes, outputs, inputs, safety)
    return [b.row() for b in builders.values()]


def impulse_rows(
    legged: LeggedRobot, modes: ContactModes, seed: int, states: int, safety: float
) -> list[DerivativeRow]:
    """The ``impulse`` rows (see the module)."""
    robot = legged.robot
    S, nq, nv = StateManifold(robot), robot.nq, robot.nv
    outputs, inputs = [f"v+:{j}" for j in velocity_names(robot)], tangent_names(robot)
    sets = contact_sets(legged)
    builders = {(label, k): RowBuilder(f"impulse dv+/d{k} ({label})", f"dv+/d{k}")
                for label, _ in sets for k in ("q", "v-")}  # fmt: skip
    for s in range(states):
        x = legged_state(legged, generator(seed, "legged impulse", s), SPREAD["impulse"])
        for label, down in sets:
            blocks = {(label, "q"): (slice(0, nv), slice(0, nv)), (label, "v-"): (slice(0, nv), slice(nv, 2 * nv))}

            def value(dz, x=x, down=down):
                y = S.integrate(x, dz)
                return modes.impulse(y[:nq], y[nq:], down)

            def jacobian(dz, x=x, down=down):
                y = S.integrate(x, dz)
                return np.hstack(modes.impulse_derivatives(y[:nq], y[nq:], down)[1:])

            _compare(builders, blocks, s, value, jacobian, tangent_sizes(robot, x), outputs, inputs, safety)
    return [b.row() for b in builders.values()]


class Trot(NamedTuple):
    """The trot controller the ``legged-*`` rows check, and its horizon's start ``t0`` [s], the first
    touchdown's step and a two-feet stance step before it (:func:`trot_start`)."""

    controller: LeggedNVC
    t0: float
    touchdown: int
    stance: int

    @classmethod
    def make(cls, legged: LeggedRobot, settings: LeggedSettings) -> Trot:
        weights = replace(LeggedWeights.from_model(legged), mu=MU)
        controller = make_legged_controller(legged, "trot", settings, weights)
        return cls(controller, *trot_start(controller.problem.discretization.schedule))


def trot_start(schedule: HorizonSchedule) -> tuple[float, int, int]:
    """``(t0, k_td, k_st)``: the first multiple ``t0`` of ``dt`` [s] whose horizon has its first
    touchdown at step ``k_td = max(2, N // 4)``, and its first step ``k_st >= 1`` on some feet only.

    Raises:
        RuntimeError: no such start within two gait periods (a changed gait).
    """
    N, dt, want = schedule.N, schedule.dt, max(2, schedule.N // 4)
    for j in range(int(np.ceil(2.0 * schedule.gait.period / dt)) if np.isfinite(schedule.gait.period) else 0):
        schedule.start(j * dt)
        touchdowns = np.flatnonzero(schedule.touchdown[:N])
        stance = [k for k in range(1, want) if not schedule.down[k].all()]
        if touchdowns.size and touchdowns[0] == want and stance:
            return j * dt, want, stance[0]
    raise RuntimeError(f"no start of the {schedule.gait.name} gait has its first touchdown at step {want}")


class _Knot:
    """Step ``k`` of a scheduled discretization as a one-step map (what :class:`~.steps.StepCheck` differentiates)."""

    def __init__(self, disc: ScheduledContactEuler, k: int):
        self.disc, self.k = disc, k

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.disc.step_at(self.k, x, u)

    def jacobians(self, x: np.ndarray, u: np.ndarray):
        return self.disc.step_jacobians_at(self.k, x, u)


def step_rows(trot: Trot, seed: int, states: int, safety: float) -> list[DerivativeRow]:
    """The ``legged-step`` rows (see the module): the horizon started from one random state, each
    step from another, under the reference torques of its step plus a random offset."""
    problem = trot.controller.problem
    disc, cost, robot = problem.discretization, problem.cost_model, problem.robot
    legged = cost.legged
    x_start = legged_state(legged, generator(seed, "legged step start", 0), SPREAD["step"])
    disc.start(trot.t0, x_start)
    cost.start(x_start)
    rows = []
    feet = ", ".join(f for f, d in zip(legged.feet, disc.schedule.down[trot.stance]) if d)
    for k, what in ((trot.touchdown, "touchdown"), (trot.stance, f"stance {feet}")):
        points = []
        for s in range(states):
            rng = generator(seed, f"legged step {what}", s)
            x = legged_state(legged, rng, SPREAD["step"])
            points.append((x, cost.U_ref[k] + PLAN_SPREAD["step"] * legged.torque_limit * rng.uniform(-1, 1, robot.nu)))
        knot = _Knot(disc, k)
        rows += StepCheck(robot, knot, points, safety).rows("legged-step", f"({what}, step {k})", knot.jacobians)
    return rows


def _draw(trot: Trot, rng: np.random.Generator, what: str, plan, rollout) -> tuple[np.ndarray, np.ndarray]:
    """``(x0, U)``: a random start of the trot's horizon (the schedule, anchors and references set
    there) and ``plan(x0, rng)`` (N, nu), drawn again while ``rollout(x0, U)`` (N+1, nx) is faster
    than :data:`MAX_SPEED` (see there)."""
    problem = trot.controller.problem
    cost, nq = problem.cost_model, problem.robot.nq
    for _ in range(MAX_DRAWS):
        x0 = legged_state(cost.legged, rng, SPREAD[what])
        problem.discretization.start(trot.t0, x0)
        cost.start(x0)
        U = plan(x0, rng)
        X = rollout(x0, U)
        if np.isfinite(X).all() and np.abs(X[:, nq:]).max() <= MAX_SPEED:
            break
    return x0, U


def _active_forces(cost, X: np.ndarray, U: np.ndarray) -> tuple[int, int]:
    """``(active, stance)``: the stance foot-steps whose force leaves the cone or falls below
    ``f_min`` (the force terms act there), and all stance foot-steps."""
    F, down = cost.forces(X, U), cost.schedule.down[: U.shape[0]]
    fz, ft = F[..., 2], np.linalg.norm(F[..., :2], axis=-1)
    active = down & ((ft > cost.weights.mu * fz) | (fz < cost.f_min))
    return int(active.sum()), int(down.sum())


def gradient_row(trot: Trot, seed: int, states: int, safety: float) -> tuple[DerivativeRow, tuple[int, int]]:
    """The ``legged-gradient`` row (see the module) and the force terms' activity (:func:`_active_forces`)
    summed over the states."""
    problem = trot.controller.problem
    cost, robot = problem.cost_model, problem.robot
    legged = cost.legged
    row = RowBuilder(f"legged-gradient dJ/dU (trot, touchdown at step {trot.touchdown})", "dJ/dU")
    active = (0, 0)

    def plan(x0, rng):
        return cost.U_ref + PLAN_SPREAD["gradient"] * legged.torque_limit * rng.uniform(-1.0, 1.0, cost.U_ref.shape)

    for s in range(states):
        x0, U = _draw(trot, generator(seed, "legged gradient", s), "gradient", plan, problem.rollout)
        sol = problem.adjoint(x0, U)
        a, n = _active_forces(cost, sol.X, U)
        active = (active[0] + a, active[1] + n)
        gradient_entry(row, s, robot, lambda W, x0=x0: problem.cost(x0, W), U, sol, cost_magnitude(robot, sol, U),
                       safety, gradient_at=lambda W, x0=x0: problem.adjoint(x0, W).gradient)  # fmt: skip
    return row.row(), active


def feedback_row(trot: Trot, seed: int, states: int, safety: float) -> tuple[DerivativeRow, tuple[int, int]]:
    """The ``legged-feedback`` row (see the module): the rollout held around the reference of each
    random start, the plan the reference torques plus a random offset, no input at a limit's kink
    (:func:`~.feedback.primed_point`'s rule); and how many inputs ``sat`` clips, of all, over the states."""
    c = trot.controller
    problem, fb = c.problem, c.feedback
    cost, robot = problem.cost_model, problem.robot
    legged, S = cost.legged, StateManifold(robot)
    half = 0.5 * (fb.u_max - fb.u_min)
    row = RowBuilder(f"legged-feedback dJ/dV (trot, touchdown at step {trot.touchdown})", "dJ/dV")
    clipped = (0, 0)

    def plan(x0, rng):
        fb.track(cost.X_ref, cost.U_ref, *c.reference_jacobians())
        V = cost.U_ref + PLAN_SPREAD["feedback"] * legged.torque_limit * rng.normal(size=cost.U_ref.shape)
        return away_from_kinks(fb, S, x0, V, half)

    for s in range(states):
        x0, V = _draw(trot, generator(seed, "legged feedback", s), "feedback", plan, lambda x0, V: fb.rollout(x0, V)[0])
        sol, _ = fb.adjoint(x0, V)
        free = fb.rollout(x0, V)[2]
        clipped = (clipped[0] + int((free == 0).sum()), clipped[1] + free.size)
        gradient_entry(row, s, robot, lambda W, x0=x0: fb.cost(x0, W).J, V, sol, cost_magnitude(robot, sol, V),
                       safety, gradient_at=lambda W, x0=x0: fb.adjoint(x0, W)[0].gradient)  # fmt: skip
    return row.row(), clipped
