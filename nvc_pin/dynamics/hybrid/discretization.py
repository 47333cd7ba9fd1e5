"""``HybridDiscretization``: the control-step map with impacts inside the step.

One control step of ``dt`` from ``x`` under a constant ``u``:

1. ``x1 = Phi(x, u, dt)`` (:mod:`.flow`). If the guard crosses zero from above and is
   armed at the crossing, locate ``s`` with ``phi(Phi(x, u, s)) = 0`` (:mod:`.events`).
2. ``x- = Phi(x, u, s)``, ``x+ = Delta(x-)`` (impact + relabelling),
   ``x' = Phi(x+, u, dt - s)``. At most one impact per substep: the remainder is not
   searched again (right after touchdown the new swing foot is behind the stance foot, so
   the guard would not be armed anyway).

The step Jacobian differentiates all of it, the event time included. With
``G = D phi(x-)`` and the implicit function ``s(x, u)``,

.. math::
    \\frac{\\partial s}{\\partial x} = -\\frac{G\\,\\Phi^1_x}{G\\,\\Phi^1_s},\\qquad
    F_x = \\Phi^2_x\\,D\\Delta\\,(\\Phi^1_x + \\Phi^1_s\\,\\partial_x s) - \\Phi^2_h\\,\\partial_x s,

and likewise for ``F_u`` (plus ``Phi^2_u``). As ``dt -> 0`` this tends to the saltation
matrix ``Pi = D Delta + (f+ - D Delta f-) D phi / (D phi f-)``. The ordinary
discrete adjoint of :class:`~nvc_pin.ocp.problem.ControlProblem` then gives the exact gradient
of its grid-sampled cost through impacts, unchanged: the continuous-time reset's
running-cost jump term has no separate counterpart, because that ``J`` samples ``l`` on the
grid and this is its exact derivative (tests: finite differences to ~1e-6 relative; with
the event-time term dropped the gradient is visibly wrong).

Events of the last :meth:`rollout` / :meth:`rollout_jacobians` are in :attr:`events` as
``(k, s)``: grid step and event time inside that control step [s]; :meth:`step` appends
to the list (a plant's caller reads and clears it).

Compiled path: :class:`HybridSweeps` of ``nvc_pin/backends/native/hybrid_sweeps.cpp`` runs the same
fast rollout, derivative sweep and (Euler or RK4) control step in one C++ loop, events
included (location, impact, relabelling, the impact step's Jacobian), calling the same
Pinocchio algorithms with the same contact models and proximal settings; it is used when
it builds, the model is flat and no state-dependent external force (``stance.tau_ext``) is
set, and it agrees with the Python path to rounding (tests). A constant generalized force
held over the step (``stance.tau_hold``, a push in zero-order hold) enters the compiled
plant step as part of ``tau``; rollouts with one take the step-by-step path. It copies the
system's contact models, settings, guard height and lead at construction
(:mod:`.compiled_sweeps`): make a new discretization after changing them. A stance computed on a
pinned chain (the biped's :class:`~nvc_pin.systems.biped.pinned.PinnedStance`) runs there on the
chain's generated code; its Python twin takes the step-by-step path. :attr:`open_update` runs NVC's
whole update on these loops in one call. ``backend="python"`` or ``NVC_PIN_NATIVE=0`` keep the
Python path.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pinocchio as pin

from ...backends.choice import check_backend, compiled_module
from ...exceptions import InvalidParameter
from ...model.robot import Robot
from ..discretization_base import Discretization
from ..euler import assemble_euler_jacobians
from .compiled_sweeps import make_hybrid_sweeps
from .events import locate_crossing
from .flow import FLOWS
from .system import LeggedHybridSystem


class HybridDiscretization(Discretization):
    """Stance flow + touchdown resets, with the :class:`~nvc_pin.dynamics.discretization.Discretization` interface.

    Args:
        robot: the robot.
        dt: control step [s].
        system: the :class:`LeggedHybridSystem` (stance dynamics, guard, reset).
        scheme: ``"euler"`` (semi-implicit, with exact Jacobians) or ``"rk4"`` (values only:
            a plant).
        substeps: integration steps per control step (each may hold an impact).
        backend: ``"auto"`` (default): the compiled loops (:mod:`nvc_pin.backends.native`, module
            ``hybrid_sweeps``, with the costate passes of ``euler_sweeps``) when they built and the
            model is flat, else the Python path (the same numbers to rounding); ``"python"``: the
            Python path, the reference; ``"compiled"``: the compiled loops, or
            :class:`~nvc_pin.exceptions.NativeUnavailable` (a module did not load, or a model that
            is not flat).
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        system: LeggedHybridSystem,
        *,
        scheme: Literal["euler", "rk4"] = "euler",
        substeps: int = 1,
        backend: str = "auto",
    ):
        super().__init__(robot, dt)
        check_backend(backend, "HybridDiscretization")
        if scheme not in FLOWS:
            raise InvalidParameter("scheme", scheme, f"one of {sorted(FLOWS)}")
        if int(substeps) != substeps or substeps < 1:
            raise InvalidParameter("substeps", substeps, "a whole number >= 1")
        self.name = f"hybrid-{scheme}"
        self.system = system
        self.flow = FLOWS[scheme](system.stance, robot.is_flat)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.events: list[tuple[int, float]] = []
        self._k = 0
        self._offset = 0.0  # start of the current substep inside the control step [s]
        #: record the stance contact force (a plant); the controller's model skips it
        self.record_contact_force = False
        #: stance contact force (3,) [N] at the start of the last substep (when recorded)
        self.contact_force = np.zeros(3)
        self.last_impact: tuple[np.ndarray, np.ndarray] | None = None
        self._X_jac: dict[int, np.ndarray] = {}  # states of the derivative sweep (own buffer)
        #: the compiled loops (or None) and what they call by address (kept alive with them)
        self._hybrid, self._hybrid_kept = (make_hybrid_sweeps(robot, system, self.B, self.dt, backend,
                                                              f"HybridDiscretization ({self.name})")
                                           if backend != "python" else (None, None))
        # :attr:`native`: the Euler sweeps' module (its costate passes go with these Jacobians), when
        # the hybrid sweeps build
        if self._hybrid is not None:
            self._native = compiled_module(backend, f"HybridDiscretization ({self.name})", "euler_sweeps")

    @property
    def open_update(self):
        """The compiled :class:`HybridSweeps`, whose ``nvc_update`` runs NVC's whole update on the open
        rollout (Algorithm I over its sweeps and rollouts, ``algorithm_one.hpp``), when the compiled fast
        path applies (Euler, one substep, no external force); else ``None``."""
        return self._hybrid if self._hybrid is not None and self._fast() else None

    @property
    def uses_native(self) -> bool:
        """Whether the compiled loops (:mod:`nvc_pin.backends.native`, ``hybrid_sweeps``) are in use
        (for a plant: as long as no state-dependent external force ``stance.tau_ext`` is set)."""
        return self._hybrid is not None

    def _native_events(self, events) -> None:
        """Take the events of a compiled call; :attr:`last_impact` from the last of them."""
        self.events = list(events)
        if self.events:
            self.last_impact = self._hybrid.last_impact()

    # ------------------------------------------------------------ values
    def _crossing(self, x: np.ndarray, x1: np.ndarray, u: np.ndarray, h: float, a: np.ndarray | None):
        """Event time in ``(0, h]`` of a substep from ``x`` ending at ``x1``, or ``None``."""
        guard = self.system.guard
        g0 = guard.value(x)
        if not g0 > 0.0:
            return None
        gh = guard.value(x1)
        if gh > 0.0:
            return None
        if a is not None:  # Euler: the acceleration does not depend on the step length

            def g(s):
                return guard.value(self.flow.from_acceleration(x, a, s))
        else:

            def g(s):
                return guard.value(self.flow.step(x, u, s))

        s = locate_crossing(g, h, g0, gh)
        xm = self.flow.from_acceleration(x, a, s) if a is not None else self.flow.step(x, u, s)
        if not guard.armed(xm):
            return None
        return s, xm

    def _substep(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        nq = self.model.nq
        if self.flow.name == "euler":
            a = self.system.stance.acceleration(x[:nq], x[nq:], u)
            if self.record_contact_force:
                self.contact_force = self.system.stance.contact_force()
            x1 = self.flow.from_acceleration(x, a, h)
        else:
            a = None
            if self.record_contact_force:
                self.system.stance.acceleration(x[:nq], x[nq:], u)
                self.contact_force = self.system.stance.contact_force()
            x1 = self.flow.step(x, u, h)
        ev = self._crossing(x, x1, u, h, a)
        if ev is None:
            return x1
        s, xm = ev
        xp = self.system.reset(xm)
        self.events.append((self._k, self._offset + s))
        self.last_impact = (xm, xp)
        return self.flow.step(xp, u, h - s) if h - s > 0 else xp

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One control step (nq+nv,) -> (nq+nv,), impacts included.

        ``stance.tau_hold`` (a constant generalized force [N, N m], if set) is added to ``B u``
        on both paths; ``stance.tau_ext`` (a function of ``q``) takes the Python path.
        """
        stance = self.system.stance
        if self._hybrid is not None and stance.tau_ext is None:
            tau = self.B @ u if stance.tau_hold is None else self.B @ u + stance.tau_hold
            xn, events, force = self._hybrid.step(np.asarray(x, dtype=float), tau, self.substeps, self.flow.name == "rk4")
            if events:
                self.events.extend((self._k, s) for _, s in events)
                self.last_impact = self._hybrid.last_impact()
            if self.record_contact_force:
                self.contact_force = force
            return xn
        for j in range(self.substeps):
            self._offset = j * self.h
            x = self._substep(x, u, self.h)
        self._offset = 0.0
        return x

    def step_with(self, x: np.ndarray, law, samples: int) -> np.ndarray:
        """One control step from ``x`` with the control ``law(i, x_i)`` held over substeps
        ``i p .. (i + 1) p - 1`` (``p = substeps / samples``, a whole number the caller checked),
        ``x_i`` the state at the first of them; impacts included, as in :meth:`step`.

        Always the Python path (the compiled step holds one control over the whole step); a
        ``stance.tau_hold`` or ``stance.tau_ext`` acts as in :meth:`step`.
        """
        per = self.substeps // samples
        u = None
        for j in range(self.substeps):
            if j % per == 0:
                u = law(j // per, x)
            self._offset = j * self.h
            x = self._substep(x, u, self.h)
        self._offset = 0.0
        return x

    # --------------------------------------------------------- jacobians
    def _substep_jacobians(self, x: np.ndarray, u: np.ndarray, h: float):
        flow = self.flow
        x1, Fx, Fu, Fh = flow.jacobians(x, u, h)
        a = Fh[self.model.nv :].copy()
        ev = self._crossing(x, x1, u, h, a)
        if ev is None:
            return x1, Fx, Fu
        s, _ = ev
        xm, F1x, F1u, F1s = flow.jacobians(x, u, s)
        G = self.system.guard.gradient(xm)
        xp, DD = self.system.reset_jacobian(xm)
        self.events.append((self._k, self._offset + s))
        self.last_impact = (xm, xp)
        x2, F2x, F2u, F2h = flow.jacobians(xp, u, h - s)
        den = float(G @ F1s)
        ds_dx = -(G @ F1x) / den
        ds_du = -(G @ F1u) / den
        M = F2x @ DD
        Fx = M @ (F1x + np.outer(F1s, ds_dx)) - np.outer(F2h, ds_dx)
        Fu = M @ (F1u + np.outer(F1s, ds_du)) + F2u - np.outer(F2h, ds_du)
        return x2, Fx, Fu

    def step_jacobians(self, x: np.ndarray, u: np.ndarray):
        """``(x', F_x, F_u)`` of one control step, exact through an impact (event time included)."""
        if self.flow.name != "euler":
            raise InvalidParameter("scheme", self.flow.name, "'euler' for Jacobians")
        xn, Fx, Fu = self._substep_jacobians(x, u, self.h)
        for j in range(1, self.substeps):
            self._offset = j * self.h
            xn, Fx2, Fu2 = self._substep_jacobians(xn, u, self.h)
            Fx, Fu = Fx2 @ Fx, Fx2 @ Fu + Fu2
        self._offset = 0.0
        return xn, Fx, Fu

    # ----------------------------------------------------------- sweeps
    def _fast(self) -> bool:
        return (
            self.flow.name == "euler"
            and self.substeps == 1
            and self.robot.is_flat
            and self.model.nq == self.model.nv  # q + dt v is the integration
            and self.system.stance.tau_ext is None
            and self.system.stance.tau_hold is None
        )

    def rollout(self, x0: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """States ``X`` (N+1, nx); events in :attr:`events`.

        Fast path (Euler, one substep, flat model): the stance flow in place; the guard at
        ``x[k]`` is read from the kinematics the dynamics call at ``x[k]`` already computed,
        and a step whose end crosses the guard is redone by :meth:`step` (with its event).
        """
        self.events = []
        N = U.shape[0]
        X = self.buffers(N).X if out is None else out
        X[0] = x0
        if self._hybrid is not None and self._fast() and X.flags.c_contiguous:
            tau = np.dot(U, self.B.T, out=self.buffers(N).tau)
            self._native_events(self._hybrid.rollout(tau, X))
            return X
        if not (self._fast() and self.system.stance.chain is None):
            for k in range(N):
                self._k = k
                X[k + 1] = self.step(X[k], U[k])
            return X
        model, dt, nq = self.model, self.dt, self.model.nq
        sd = self.system.stance
        data, cms, cds, st = sd.data, sd.cmodels, sd.cdatas, sd.settings
        tau = U @ self.B.T
        Q, V = X[:, :nq], X[:, nq:]
        cdyn, placement = pin.constraintDynamics, pin.updateFramePlacement
        sw, z0 = self.system.guard.swing_id, self.system.guard.ground_height
        q, v = X[0, :nq].copy(), X[0, nq:].copy()
        g_prev = None
        for k in range(N + 1):
            if k < N:
                a = cdyn(model, data, q, v, tau[k], cms, cds, st)
                g = placement(model, data, sw).translation[2] - z0
            else:
                g = self.system.guard.value(X[N])
            if g_prev is not None and g_prev > 0.0 and g <= 0.0:
                # the previous step crossed the guard: redo it with event location
                self._k = k - 1
                X[k] = self.step(X[k - 1], U[k - 1])
                q, v = X[k, :nq].copy(), X[k, nq:].copy()
                if k < N:
                    a = cdyn(model, data, q, v, tau[k], cms, cds, st)
                    g = placement(model, data, sw).translation[2] - z0
                else:
                    g = self.system.guard.value(X[N])
            g_prev = g
            if k < N:
                v = v + dt * a
                q = q + dt * v
                Q[k + 1] = q
                V[k + 1] = v
        return X

    def rollout_jacobians(self, x0: np.ndarray, U: np.ndarray):
        """``(X, Fx, Fu)`` in internal buffers (``X`` apart from :meth:`rollout`'s); events in :attr:`events`.

        Fast path (Euler, one substep, flat model): derivatives stored per step, the
        Jacobians of the smooth steps assembled in batch, a step that crosses the guard
        redone by :meth:`step_jacobians` (event time included).
        """
        self.events = []
        N = U.shape[0]
        buf = self.buffers(N)
        X = self._X_jac.get(N)
        if X is None:
            X = self._X_jac[N] = np.zeros((N + 1, self.robot.nx))
        X[0] = x0
        if self._hybrid is not None and self._fast():
            n, nu = self.robot.ndx, self.robot.nu
            tau = np.dot(U, self.B.T, out=buf.tau)
            self._native_events(self._hybrid.sweep(tau, X, buf.Fx.reshape(N * n, n), buf.Fu.reshape(N * n, nu)))
            return X, buf.Fx, buf.Fu
        if not (self._fast() and self.system.stance.chain is None):
            for k in range(N):
                self._k = k
                X[k + 1], buf.Fx[k], buf.Fu[k] = self.step_jacobians(X[k], U[k])
            return X, buf.Fx, buf.Fu
        special = self._sweep_smooth(X, U, buf)
        self._assemble(buf)
        for k, (Fx, Fu) in special.items():
            buf.Fx[k], buf.Fu[k] = Fx, Fu
        return X, buf.Fx, buf.Fu

    def _sweep_smooth(self, X: np.ndarray, U: np.ndarray, buf) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """The fast path's loop: states into ``X`` (``X[0]`` set), the constrained ABA derivatives
        of every step into ``buf``; a step that crosses the guard is redone by :meth:`step_jacobians`.

        Returns:
            ``{k: (F_x, F_u)}`` of the steps with an impact, which replace the smooth assembly.
        """
        N = U.shape[0]
        model, dt, nq = self.model, self.dt, self.model.nq
        sd = self.system.stance
        data, cms, cds, st = sd.data, sd.cmodels, sd.cdatas, sd.settings
        tau = U @ self.B.T
        Q, V = X[:, :nq], X[:, nq:]
        cdyn, cder, placement = (
            pin.constraintDynamics,
            pin.computeConstraintDynamicsDerivatives,
            pin.updateFramePlacement,
        )
        sw, z0 = self.system.guard.swing_id, self.system.guard.ground_height
        dadq, dadv, Minv = buf.dadq, buf.dadv, buf.Minv
        special = {}
        g_prev = None
        for k in range(N + 1):
            if k < N:
                a = cdyn(model, data, Q[k], V[k], tau[k], cms, cds, st)
                g = placement(model, data, sw).translation[2] - z0
            else:
                g = self.system.guard.value(X[N])
            if g_prev is not None and g_prev > 0.0 and g <= 0.0:
                self._k = k - 1
                n_ev = len(self.events)
                X[k], Fx, Fu = self.step_jacobians(X[k - 1], U[k - 1])
                if len(self.events) > n_ev:
                    special[k - 1] = (Fx, Fu)
                if k < N:
                    a = cdyn(model, data, Q[k], V[k], tau[k], cms, cds, st)
                    g = placement(model, data, sw).translation[2] - z0
                else:
                    g = self.system.guard.value(X[N])
            g_prev = g
            if k < N:
                np.add(V[k], dt * a, out=V[k + 1])
                np.add(Q[k], dt * V[k + 1], out=Q[k + 1])
                cder(model, data, cms, cds, st)
                dadq[k] = data.ddq_dq
                dadv[k] = data.ddq_dv
                Minv[k] = data.ddq_dtau
        return special

    def _assemble(self, buf) -> None:
        """Smooth-step Jacobians from the stored derivatives (flat model, batched)."""
        assemble_euler_jacobians(buf, self.dt, self.B)
