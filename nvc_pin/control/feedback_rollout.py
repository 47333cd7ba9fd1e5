"""A pre-stabilised (closed-loop) rollout for NVC: the plan is a feedforward around a tracking feedback.

Open-loop shooting on an unstable system is badly conditioned: on the upright cart-pole a state
error grows like ``e^{4.6 t}``, so ``p_k`` spans orders of magnitude over the horizon and eq. (8),
whose update is largest where the sensitivity is smallest (``w_k ~ alpha_d / p_k`` for
``|p_k| >> sqrt(R)``), barely changes the first controls, the ones that act as feedback. When the
plant differs from the model, the shifted plan no longer fits the measured state, and a few first-order
iterations per control step cannot repair it: the pole falls.

Here the rollout itself carries a local feedback around the last nominal trajectory ``xbar``:

.. math::
    u_k = \\mathrm{sat}(v_k + K_k (x_k \\ominus \\bar x_k)),\\qquad x_{k+1} = F(x_k, u_k).

On the nominal (``x_k = xbar_k``) the controls are the plan ``v``; a state that departs from it (model
error, noise, a push) is corrected at once, before any iteration. The gains ``K_k`` come from a
Riccati recursion on the step Jacobians along the nominal (a time-varying LQR with the cost's ``dt Q``,
``P`` and a control weight ``dt W``) and are shifted with the plan. NVC then runs unchanged on this
rollout: ``J(v)``, the costates of the closed-loop step and ``p_k = (dJ/dv_k) / dt`` feed eq. (8), and
Algorithm I compares ``J`` of the same closed-loop rollout. After each update the nominal becomes the
accepted closed-loop trajectory and the plan its controls, so ``v`` and ``xbar`` stay consistent.

Closed-loop costates (``S_k`` = 1 where ``sat`` does not clip, else 0; ``D_k`` the Jacobian of
``x (-) xbar_k`` at ``x_k``, the identity on flat manifolds, ``pin.dDifference`` on a free-flyer):

.. math::
    \\rho_N = \\nabla m,\\quad \\rho_k = (F_x + F_u S_k K_k D_k)^T \\rho_{k+1} + dt\\nabla l_x
    + D_k^T K_k^T S_k\\, dt R_u u_k,\\quad \\frac{\\partial J}{\\partial v_k} = S_k (F_u^T \\rho_{k+1} + dt R_u u_k).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..backends.choice import compiled_modules
from ..exceptions import InvalidParameter
from ..ocp.problem import AdjointSolution, ControlProblem, CostateRecursion
from ..validation import check_count, positive_float
from .loop_state import LoopState, copied, take
from .rollouts import Sensitivity
from .terminal_policy import TerminalPolicy


class ClosedLoopTrajectory(NamedTuple):
    """One closed-loop rollout: ``J``, states ``X`` (N+1, nx), applied controls ``U`` (N, nu) and
    ``S`` (N, nu), 1 where ``sat`` did not clip (``None`` when not kept)."""

    J: float
    X: np.ndarray
    U: np.ndarray
    S: np.ndarray


def riccati_gains(Fx: np.ndarray, Fu: np.ndarray, lxx: np.ndarray, luu: np.ndarray, free: np.ndarray,
                  K: np.ndarray) -> None:
    """Time-varying LQR gains along a trajectory, written into ``K`` (N, nu, n).

    ``V_N = lxx[N]``; ``K_k = -(luu + F_u^T V F_u)^-1 F_u^T V F_x`` on the inputs that are ``free``
    (N, nu) at step ``k`` (0 on the clipped ones: no feedback through a saturated input);
    ``V_k = lxx[k] + (F_x + F_u K)^T V (F_x + F_u K) + K^T luu K``.
    """
    N = Fx.shape[0]
    V = lxx[N].copy()
    for k in range(N - 1, -1, -1):
        A, B = Fx[k], Fu[k]
        VB = V @ B
        H = luu + B.T @ VB
        Kk = np.zeros((B.shape[1], A.shape[0]))
        f = free[k]
        if f.any():
            Kk[f] = -np.linalg.solve(H[np.ix_(f, f)], VB[:, f].T @ A)
        K[k] = Kk
        Acl = A + B @ Kk
        V = lxx[k] + Acl.T @ V @ Acl + Kk.T @ luu @ Kk
        V = 0.5 * (V + V.T)


class FeedbackRollout:
    """The closed-loop rollout, its cost, its exact gradient and its gains (see the module).

    Args:
        problem: the finite-horizon problem (its discretization, cost and step).
        u_min, u_max: control limits (nu,) of ``sat``.
        weight: the gains' control weight ``W`` [cost / (unit u^2 s)] (scalar or (nu,)): larger is
            gentler feedback. It shapes the rollout only; ``J`` is the problem's cost.
        gain_every: control steps between two gain updates (the gains are shifted in between).
        backend: ``"python"``: the Python twin (the rollout stepped in Python, the costates from the step
            Jacobians, the gains by numpy's Riccati recursion), the reference; ``"auto"`` (default):
            the compiled rollout, costates and Riccati pass where they exist (the discretization's
            compiled loops, ``euler_sweeps``, ``ilqr_passes``); ``"compiled"``: those, or
            :class:`~nvc_pin.exceptions.NativeUnavailable` naming the module that did not load
            (:mod:`nvc_pin.backends.choice`).
        terminal_policy: a :class:`~nvc_pin.control.terminal_policy.TerminalPolicy` whose step may
            replace the shift's appended one (:meth:`shift`); ``None``: the copy of the last step.

    On a configuration space that is not flat (a free-flyer base) the costates run in Python, with
    the Jacobian of ``x (-) xbar``; the rollout too, unless the discretization's compiled rollout takes
    the free-flyer's difference (:attr:`Discretization.feedback_on_manifold
    <nvc_pin.dynamics.discretization_base.Discretization.feedback_on_manifold>`, the legged robots').

    Raises:
        InvalidParameter: a bad weight or backend.
        NativeUnavailable: ``backend="compiled"`` without the compiled modules.
    """

    def __init__(self, problem: ControlProblem, u_min: np.ndarray, u_max: np.ndarray, weight=20.0,
                 gain_every: int = 1, backend: str = "auto", terminal_policy: TerminalPolicy | None = None):
        robot = problem.robot
        self.problem = problem
        self.u_min, self.u_max = u_min, u_max
        self.terminal_policy = terminal_policy
        nu, n, N = robot.nu, robot.ndx, problem.N
        w = np.broadcast_to(np.asarray(weight, dtype=float), (nu,)) if np.ndim(weight) <= 1 else None
        if w is None or w.shape != (nu,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InvalidParameter("feedback_weight", weight, f"a positive number or {nu} positive numbers")
        self.weight = w.copy()
        self.gain_every = check_count("gain_every", gain_every, 1)
        dt = problem.dt
        cost = problem.cost_model
        self._luu = np.diag(dt * self.weight)
        self._lxx = np.broadcast_to(dt * cost.Q, (N + 1, n, n)).copy()
        self._lxx[-1] = cost.P
        self._zero_lx, self._zero_lu = np.zeros((N + 1, n)), np.zeros((N, nu))
        #: the compiled costate recursion (euler_sweeps), else numpy's; the compiled Riccati pass
        self._sweeps, self._passes = compiled_modules(backend, "FeedbackRollout", ["euler_sweeps", "ilqr_passes"])
        self._costates = CostateRecursion(N, n, None)
        #: the rollout in the discretization's compiled loop when it has one (flat tangents, or a
        #: discretization whose compiled rollout takes the free-flyer's difference)
        self.compiled = backend != "python" and (robot.is_flat or problem.discretization.feedback_on_manifold)
        self.K = np.zeros((N, nu, n))
        self.reset()
        positive_float(dt, "dt")

    @property
    def uses_native_gains(self) -> bool:
        """Whether the gains come from the compiled Riccati pass."""
        return self._passes is not None

    def reset(self) -> None:
        """Forget the nominal and the gains (the next rollout is open loop)."""
        self.Xbar: np.ndarray | None = None
        #: whether the nominal is held by :meth:`track` (not replaced on :meth:`accept`)
        self.fixed_nominal = False
        self.K[:] = 0.0
        self._updates = 0

    def shift(self, plan: np.ndarray | None = None) -> None:
        """The nominal and the gains of the next control step: shifted by one step (last repeated).
        With a terminal policy and the shifted ``plan`` (N, nu), the appended step may become the
        policy's (:meth:`TerminalPolicy.append <nvc_pin.control.terminal_policy.TerminalPolicy.append>`,
        which writes ``plan[-1]``)."""
        if self.Xbar is not None:
            self.Xbar[:-1] = self.Xbar[1:]
            self.K[:-1] = self.K[1:]
            if self.terminal_policy is not None and plan is not None:
                self.terminal_policy.append(plan, self.K, self.Xbar, self.u_min, self.u_max)

    def snapshot(self) -> LoopState:
        """The nominal ``Xbar`` (N+1, nx; absent before the first update), the gains ``K``
        (N, nu, 2 nv) and ``updates``, the count of nominal updates (the gain schedule), as copies."""
        return copied({"Xbar": self.Xbar, "K": self.K, "updates": float(self._updates)})

    def restore(self, state: dict) -> None:
        """Put back a :meth:`snapshot`.

        Raises:
            InvalidParameter: a missing entry, or one that is not of a snapshot.
            ShapeError, NonFiniteError: an entry of the wrong shape, or not finite.
        """
        p = self.problem
        rest = dict(state)
        Xbar = take(rest, "Xbar", (p.N + 1, p.robot.nx), optional=True, owner="FeedbackRollout")
        K = take(rest, "K", self.K.shape, owner="FeedbackRollout")
        updates = int(take(rest, "updates", (), owner="FeedbackRollout"))
        if rest:
            raise InvalidParameter("FeedbackRollout state", sorted(rest), "only 'Xbar', 'K' and 'updates'")
        self.Xbar, self._updates = Xbar, updates
        self.K[:] = K

    # ---------------------------------------------------------------- rollout
    def rollout(self, x0: np.ndarray, V: np.ndarray):
        """``(X, U, S)``: states (N+1, nx), applied controls (N, nu) and the unclipped mask (N, nu)."""
        p = self.problem
        step, man = p.discretization.step_at, p.cost_model.manifold
        N = p.N
        X = np.empty((N + 1, p.robot.nx))
        X[0] = x0
        lo, hi = self.u_min, self.u_max
        if self.Xbar is None:
            U = np.minimum(np.maximum(V, lo), hi)
            S = (U == V).astype(float)
            for k in range(N):
                X[k + 1] = step(k, X[k], U[k])
            return X, U, S
        out = p.discretization.feedback_rollout(x0, V, self.K, self.Xbar, lo, hi) if self.compiled else None
        if out is not None:
            return out
        raw = np.empty_like(V)
        U = np.empty_like(V)
        Xbar, K = self.Xbar, self.K
        for k in range(N):
            raw[k] = V[k] + K[k] @ man.difference(Xbar[k], X[k])
            U[k] = np.minimum(np.maximum(raw[k], lo), hi)
            X[k + 1] = step(k, X[k], U[k])
        return X, U, (U == raw).astype(float)

    def cost(self, x0: np.ndarray, V: np.ndarray, first: bool = False) -> ClosedLoopTrajectory:
        """The closed-loop rollout of the plan ``V`` and its cost (``J = inf`` if not finite);
        ``first`` (a search's first candidate) changes nothing here."""
        X, U, S = self.rollout(x0, V)
        J = float(self.problem.cost_model.total(X, U, self.problem.dt)) if np.isfinite(X).all() else float("inf")
        return ClosedLoopTrajectory(J if np.isfinite(J) else float("inf"), X, U, S)

    def adjoint(self, x0: np.ndarray, V: np.ndarray, trajectory: ClosedLoopTrajectory | None = None):
        """``(solution, U)``: the closed-loop cost, costates and ``p = (dJ/dV) / dt`` (an
        :class:`~nvc_pin.ocp.problem.AdjointSolution`), and the applied controls (N, nu).
        ``trajectory``: the rollout of ``V`` from ``x0`` when :meth:`cost` already made it."""
        p = self.problem
        X, U, S = (trajectory.X, trajectory.U, trajectory.S) if trajectory is not None else self.rollout(x0, V)
        J, Gx, Gu = p.cost_model.total_and_gradients(X, U, p.dt)
        G = np.array(Gx, dtype=float)
        by_vjp = p.discretization.feedback_costates(X, U, S, self.K, G, np.zeros_like(U) if Gu is None else Gu) \
            if self.compiled else None
        if by_vjp is not None:
            rho, grad = by_vjp
        else:
            rho, grad = self._costates_by_jacobians(x0, U, S, G, Gu)
        if not (np.isfinite(J) and np.isfinite(grad).all()):
            J = float("inf")
        return AdjointSolution(J=float(J), X=X, rho=rho, gradient=grad, p=grad / p.dt), U

    def sensitivity(self, x0: np.ndarray, V: np.ndarray, trajectory: ClosedLoopTrajectory | None = None) -> Sensitivity:
        """``J`` and ``p = (dJ/dV) / dt`` of the closed-loop rollout of ``V`` (:meth:`adjoint`), with the
        rollout as the :class:`~nvc_pin.control.rollouts.Sensitivity`'s trajectory."""
        sol, U = self.adjoint(x0, V, trajectory)
        if trajectory is None:
            trajectory = ClosedLoopTrajectory(sol.J, sol.X, U, None)
        return Sensitivity(sol.J, sol.p, trajectory, None)

    def accept(self, V: np.ndarray, trajectory: ClosedLoopTrajectory) -> np.ndarray:
        """Make the kept closed-loop ``trajectory`` (of the plan ``V``) the nominal (:meth:`update`);
        the plan to keep is its applied controls. With a :attr:`fixed_nominal` (set by
        :meth:`track`) the nominal stays and the plan kept is the feedforward ``V``."""
        if self.fixed_nominal:
            return V
        self.update(trajectory.X, trajectory.U)
        return trajectory.U

    def first_control(self, x0: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """The rollout's first applied control ``sat(v0 + K_0 (x0 (-) Xbar_0))`` (nu,): what the plant gets
        when the plan kept is the feedforward (:attr:`fixed_nominal`)."""
        if self.Xbar is None:
            return np.clip(v0, self.u_min, self.u_max)
        dx = self.problem.cost_model.manifold.difference(self.Xbar[0], x0)
        return np.clip(v0 + self.K[0] @ dx, self.u_min, self.u_max)

    def track(self, X: np.ndarray, U: np.ndarray, Fx: np.ndarray, Fu: np.ndarray) -> None:
        """Hold the feedback around a given nominal from now on: ``Xbar = X`` (N+1, nx) with the
        Riccati gains along the given step Jacobians ``Fx`` (N, 2nv, 2nv), ``Fu`` (N, 2nv, nu) at
        ``(X_k, U_k)``; :meth:`accept` then keeps the feedforward and leaves the nominal. A caller
        with a reference trajectory (a legged robot's stance) calls it before each update, so the
        rollout is stabilised around the reference rather than around the last plan."""
        self.fixed_nominal = True
        self.Xbar = np.array(X, dtype=float)
        self._riccati(np.ascontiguousarray(Fx), np.ascontiguousarray(Fu), U)
        self._updates += 1

    def hold(self, X: np.ndarray, K: np.ndarray) -> None:
        """:meth:`track` with gains ``K`` (N, nu, 2nv) already computed along ``X`` (N+1, nx) (a caller
        that keeps them, :meth:`LeggedNVC.track_reference
        <nvc_pin.systems.legged.controller.LeggedNVC.track_reference>`)."""
        if K.shape != self.K.shape:
            raise InvalidParameter("K", K.shape, f"gains of shape {self.K.shape}")
        self.fixed_nominal = True
        self.Xbar = np.array(X, dtype=float)
        self.K[:] = K
        self._updates += 1

    def _costates_by_jacobians(self, x0, U, S, G, Gu):
        """``(rho, dJ/dV)`` from the step Jacobians (the reference; any discretization)."""
        X, Fx, Fu = self.problem.discretization.rollout_jacobians(x0, U)
        SK = S[:, :, None] * self.K  # (N, nu, n)
        D = None if self.Xbar is None else self.problem.cost_model.manifold.difference_jacobians(self.Xbar[:-1],
                                                                                               X[:-1])
        if D is not None:
            SK = np.matmul(SK, D)
        Fx = Fx + np.matmul(Fu, SK)
        if Gu is not None:
            G[:-1] += np.einsum("kij,ki->kj", SK, Gu)
        N, n, nu = Fx.shape[0], Fx.shape[1], S.shape[1]
        if self._sweeps is not None:  # rho and F_u^T rho_{k+1} in one compiled pass
            rho, grad = np.empty((N + 1, n)), np.empty((N, nu))
            self._sweeps.costates_gradient(np.ascontiguousarray(Fx).reshape(-1, n),
                                           np.ascontiguousarray(Fu).reshape(-1, nu), G, rho, grad)
        else:
            rho = self._costates.solve(Fx, G).copy()
            grad = np.einsum("kij,ki->kj", Fu, rho[1:])
        if Gu is not None:
            grad = grad + Gu
        return rho, S * grad

    # ------------------------------------------------------------------ gains
    def update(self, X: np.ndarray, U: np.ndarray) -> None:
        """Make ``(X, U)`` the nominal; every ``gain_every`` calls, new gains along it."""
        self.Xbar = np.array(X, dtype=float)
        if self._updates % self.gain_every == 0:
            self._gains(U)
        self._updates += 1

    def _gains(self, U: np.ndarray) -> None:
        p = self.problem
        _, Fx, Fu = p.discretization.rollout_jacobians(self.Xbar[0], U)
        self._riccati(Fx, Fu, U, p.cost_model.gain_weights(self.Xbar, p.dt))

    def _riccati(self, Fx: np.ndarray, Fu: np.ndarray, U: np.ndarray, lxx: np.ndarray | None = None) -> None:
        """The gains along ``(Fx, Fu)`` with the state weights ``lxx`` (N+1, n, n), default the
        cost's constant ``dt Q`` and ``P``."""
        if not (np.isfinite(Fx).all() and np.isfinite(Fu).all()):
            self.K[:] = 0.0
            return
        lxx = self._lxx if lxx is None else np.ascontiguousarray(lxx)
        lo, hi = self.u_min - U, self.u_max - U
        if self._passes is not None:
            N, n, nu = Fx.shape[0], Fx.shape[1], U.shape[1]
            c = np.ascontiguousarray
            ok, _, _ = self._passes.backward(
                c(Fx).reshape(N * n, n), c(Fu).reshape(N * n, nu), self._zero_lx, lxx.reshape(-1, n),
                self._zero_lu, self._luu, lo, hi, 0.0, True, np.empty((N, nu)), self.K.reshape(N * nu, n),
                np.empty((N + 1, n)), np.empty((N + 1) * n * n).reshape((N + 1) * n, n), np.empty((N, nu)),
            )
            if not ok:
                self.K[:] = 0.0
            return
        riccati_gains(Fx, Fu, lxx, self._luu, (lo < 0.0) & (hi > 0.0), self.K)
