"""Semi-implicit Euler through a contact schedule: :class:`ScheduledContactEuler`.

Step ``k`` of a horizon that starts at ``t0`` runs in the mode ``C_k`` of the gait at
``t0 + k dt`` (:class:`~nvc_pin.systems.legged.gait.HorizonSchedule`):

.. math::
    v^+ = \\begin{cases} \\mathrm{impulse}_{C_k}(q, v) & \\text{a foot touches down at } k\\\\ v\\end{cases},\\qquad
    v' = v^+ + dt\\, a_{C_k}(q, v^+, B u),\\qquad q' = q \\oplus dt\\, v'

with ``a`` from the constrained dynamics (:class:`~nvc_pin.systems.legged.contact.ContactModes`).
The Jacobians are exact on the free-flyer's tangent space: the Euler step's (``pin.dIntegrate``)
times the impulse's, ``[[I, 0], [dv+/dq, dv+/dv]]``. Since the schedule is a function of time, not
of the state, there is no event-time (saltation) term: the touchdown Jacobian is the impulse's.

:meth:`ScheduledContactEuler.step_at` takes the knot ``k``; :meth:`~ScheduledContactEuler.step`
is step 0, the one a plant-side model applies from the measured state.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...dynamics.discretization_base import Discretization
from ...model.manifold import StateManifold
from ...model.robot import Robot
from .contact import ContactModes
from .gait import HorizonSchedule

#: a foot due on the ground but higher than this above it [m] is landing late
LATE_HEIGHT = 0.005
#: the speed [m/s] a late foot is taken to come down at
LANDING_SPEED = 0.3
#: a swinging foot past this phase and within LATE_HEIGHT of the ground has landed early
EARLY_PHASE = 0.5


class ScheduledContactEuler(Discretization):
    """Semi-implicit Euler on the contact schedule ``schedule`` (see the module).

    Args:
        robot: the robot (free-flyer base); dt: step [s].
        modes: the contact dynamics (:class:`ContactModes`).
        schedule: the horizon's contact schedule (shared with the cost; the controller calls its
            ``start(t)`` before each update).
    """

    name = "legged-euler"

    def __init__(self, robot: Robot, dt: float, modes: ContactModes, schedule: HorizonSchedule):
        super().__init__(robot, dt)
        self.modes, self.schedule = modes, schedule
        self.data = None  # every mode has its own pin.Data (ContactModes)
        #: differences and their Jacobians on the free flyer's manifold, batched over many states
        self.manifold = StateManifold(robot)
        #: height of a foot frame on the ground [m] (the feet's anchors), ``None``: where it is
        self.ground: float | None = None
        #: hold a foot that is late to land in the air, and one that landed early on the ground (:meth:`start`)
        self.late_landing = False
        self.early_landing = False
        #: the forces of the last step at each knot, with its (x, u): reused by :meth:`forces_at`
        self._forces: dict[int, tuple] = {}

    def start(self, t0: float, x0: np.ndarray) -> None:
        """The horizon that starts at ``t0`` [s] from ``x0``: the gait sampled from ``t0``, the feet on
        the ground anchored where they are at ``x0`` in the plane, at :attr:`ground` in height. With
        :attr:`late_landing` on, a foot the gait has on the ground but ``x0`` shows above it (a late
        touchdown) stays in the air until it can reach the ground at :data:`LANDING_SPEED`; with
        :attr:`early_landing` on, a foot the gait has in the second half of its swing but ``x0`` shows on
        the ground (within :data:`LATE_HEIGHT`) stays on it until the gait lands it."""
        s = self.schedule
        s.start(t0)
        if (self.late_landing or self.early_landing) and self.ground is not None:
            data = self.modes.free_data
            pin.framesForwardKinematics(self.model, data, x0[: self.model.nq])
            for i, fid in enumerate(self.modes.foot_ids):
                above = data.oMf[fid].translation[2] - self.ground
                if self.late_landing and s.down[0, i] and above > LATE_HEIGHT:
                    s.land_late(i, int(np.ceil(above / (LANDING_SPEED * self.dt))))
                elif self.early_landing and not s.down[0, i] and s.phase[0, i] >= EARLY_PHASE \
                        and above <= LATE_HEIGHT:
                    s.land_early(i)
        self.modes.anchor(x0[: self.model.nq], s.down[0], self.ground)
        self._forces.clear()

    def _knot(self, k: int) -> int:
        return min(int(k), self.schedule.N)

    def step_at(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Step ``k`` of the horizon from ``x`` (nq+nv,) under ``u`` (nu,)."""
        nq, dt, model = self.model.nq, self.dt, self.model
        k = self._knot(k)
        down = self.schedule.keys[k]
        q, v = x[:nq], x[nq:]
        if self.schedule.touchdown[k]:
            v = self.modes.impulse(q, v, down)
        vn = v + dt * self.modes.acceleration(q, v, self.B @ u, down)
        self._forces[k] = (x.copy(), u.copy(), self.modes.forces(down))
        return np.concatenate([pin.integrate(model, q, dt * vn), vn])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Step 0 of the horizon (:meth:`step_at`)."""
        return self.step_at(0, x, u)

    def _stance_derivatives(self, k: int, x: np.ndarray, u: np.ndarray):
        """``(down, q, v+, D, sd)`` of step ``k``: the contact set, the configuration, the velocity after
        the touchdown impulse if there is one, its Jacobian ``D = [[I, 0], [dv+/dq, dv+/dv]]`` (``None``
        without a touchdown) and the stance solve's :class:`StanceDerivatives` at ``(q, v+, B u)``."""
        nq, nv = self.model.nq, self.model.nv
        k = self._knot(k)
        down = self.schedule.keys[k]
        q, v = x[:nq], x[nq:]
        D = None
        if self.schedule.touchdown[k]:
            v, dvq, dvv = self.modes.impulse_derivatives(q, v, down)
            D = np.eye(2 * nv)
            D[nv:, :nv], D[nv:, nv:] = dvq, dvv
        return down, q, v, D, self.modes.derivatives(q, v, self.B @ u, down)

    def step_jacobians_at(self, k: int, x: np.ndarray, u: np.ndarray):
        """``(x', F_x, F_u)`` of step ``k``."""
        model, dt = self.model, self.dt
        nv = model.nv
        _, q, v, D, sd = self._stance_derivatives(k, x, u)
        vn = v + dt * sd.a
        Jq = pin.dIntegrate(model, q, dt * vn, pin.ARG0)
        Jv = pin.dIntegrate(model, q, dt * vn, pin.ARG1)
        dvn_dx = np.hstack([dt * sd.da_dq, np.eye(nv) + dt * sd.da_dv])
        dvn_du = dt * sd.da_dtau @ self.B
        Fx = np.empty((2 * nv, 2 * nv))
        Fx[nv:] = dvn_dx
        Fx[:nv] = dt * Jv @ dvn_dx
        Fx[:nv, :nv] += Jq
        Fu = np.vstack([dt * Jv @ dvn_du, dvn_du])
        if D is not None:
            Fx = Fx @ D
        return np.concatenate([pin.integrate(model, q, dt * vn), vn]), Fx, Fu

    def step_jacobians(self, x: np.ndarray, u: np.ndarray):
        """``(x', F_x, F_u)`` of step 0."""
        return self.step_jacobians_at(0, x, u)

    def rollout(self, x0: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """States (N+1, nx) under ``U`` (a diverging rollout ends in ``inf`` / ``nan``, which the
        controller reads as ``J = inf``, without floating-point warnings)."""
        N = U.shape[0]
        X = self.buffers(N).X if out is None else out
        X[0] = x0
        with np.errstate(all="ignore"):
            for k in range(N):
                X[k + 1] = self.step_at(k, X[k], U[k])
        return X

    def rollout_jacobians(self, x0: np.ndarray, U: np.ndarray):
        N = U.shape[0]
        buf = self.buffers(N)
        buf.X_jac[0] = x0
        with np.errstate(all="ignore"):
            for k in range(N):
                buf.X_jac[k + 1], buf.Fx[k], buf.Fu[k] = self.step_jacobians_at(k, buf.X_jac[k], U[k])
        return buf.X_jac, buf.Fx, buf.Fu

    # ------------------------------------------------- contact forces (for the cost)
    def forces_at(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The contact forces (nfeet, 3) [N] of step ``k`` from ``x`` under ``u`` (zero in the air):
        the stance solve's ``lambda`` after the touchdown impulse, if any."""
        nq = self.model.nq
        k = self._knot(k)
        last = self._forces.get(k)
        if last is not None and np.array_equal(last[0], x) and np.array_equal(last[1], u):
            return last[2]
        down = self.schedule.keys[k]
        q, v = x[:nq], x[nq:]
        if self.schedule.touchdown[k]:
            v = self.modes.impulse(q, v, down)
        self.modes.acceleration(q, v, self.B @ u, down)
        return self.modes.forces(down)

    def trajectory_forces(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The contact forces (N, nfeet, 3) [N] of every step of the trajectory ``(X, U)`` (zero
        where no foot is on the ground): :meth:`forces_at` of each step with a foot down."""
        N = U.shape[0]
        F = np.zeros((N, self.modes.nfeet, 3))
        for k in np.flatnonzero(self.schedule.down[:N].any(axis=1)):
            F[k] = self.forces_at(k, X[k], U[k])
        return F

    def trajectory_force_jacobians(self, X: np.ndarray, U: np.ndarray, knots) -> list[tuple]:
        """:meth:`force_jacobians_at` of the steps ``knots`` of the trajectory ``(X, U)``."""
        return [self.force_jacobians_at(k, X[k], U[k]) for k in knots]

    def force_jacobians_at(self, k: int, x: np.ndarray, u: np.ndarray):
        """``(lambda, dlambda/dx, dlambda/du, feet)`` of step ``k``: the stacked forces (3 nC,) of the
        feet ``feet`` on the ground, and their Jacobians (3 nC, 2nv), (3 nC, nu) on the tangent space."""
        down, _, _, D, sd = self._stance_derivatives(k, x, u)
        dx = np.hstack([sd.dlam_dq, sd.dlam_dv])
        if D is not None:
            dx = dx @ D
        return sd.lam, dx, sd.dlam_dtau @ self.B, [i for i in range(self.modes.nfeet) if down[i]]
