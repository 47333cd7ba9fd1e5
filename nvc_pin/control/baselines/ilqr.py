"""Box-constrained iLQR (the paper's iLQG baseline, Section V-A, Fig. 4a, Fig. 5).

Backward pass (DDP-style Riccati recursion with the iLQR / Gauss-Newton approximation: the
dynamics' second derivatives are dropped), on the tangent space, from the exact step Jacobians
``F_x, F_u`` and the quadratic cost's derivatives ``l_x = dt D^T Q e``, ``l_xx = dt D^T Q D``
(``D`` the error Jacobian on the manifold), ``V_x[N] = D^T P e_N``, ``V_xx[N] = D^T P D``:

.. math::
    Q_x = l_x + F_x^T V_x',\\; Q_u = l_u + F_u^T V_x',\\; Q_{xx} = l_{xx} + F_x^T V_{xx}' F_x,\\;
    Q_{ux} = F_u^T V_{xx}' F_x,\\; Q_{uu} = l_{uu} + F_u^T V_{xx}' F_u

The feedforward solves the box QP ``min 1/2 du^T (Q_uu + mu I) du + Q_u^T du`` subject to
``u_min - u <= du <= u_max - u`` (projected Newton with a free / clamped set, Tassa et al.
2014); the feedback gain acts on the free set only, ``K_f = -(Q_uu + mu I)_ff^-1 Q_ux,f``,
``K_c = 0``. Then

.. math::
    V_x = Q_x + K^T Q_{uu} k + K^T Q_u + Q_{ux}^T k,\\quad
    V_{xx} = Q_{xx} + K^T Q_{uu} K + K^T Q_{ux} + Q_{ux}^T K.

Forward pass: ``u_k = clip(u_k + a k_k + K_k (x_new_k (-) x_k))`` for ``a = 1, 1/2, ...`` until
the cost decreases. The Levenberg-Marquardt ``mu`` is raised on failure, lowered on success
and carried from one control step to the next. ``mode="limited"``: one backward/forward pass
per control step (warm-started from the shifted plan); ``mode="unlimited"``: iterate until the
relative decrease falls below ``tol`` (at most ``max_iterations``).

Speed: the linearization is the discretization's derivative sweep (``rollout_jacobians``,
compiled in ``nvc_pin/backends/native/euler_sweeps.cpp``). The backward pass and, under semi-implicit
Euler, the forward pass run in ``nvc_pin/backends/native/ilqr_passes.cpp`` when it builds (the same
formulas in the same order: the backward pass agrees with the Python one to rounding, the
forward pass's states equal :meth:`SemiImplicitEuler.step` bit for bit under equal controls);
``backend="python"`` or ``NVC_PIN_NATIVE=0`` selects the pure-Python path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ...backends.choice import check_backend, compiled_module
from ...dynamics.discretization import SemiImplicitEuler
from ...exceptions import InvalidParameter, ShapeError
from ...ocp.cost import QuadraticCost
from ...ocp.problem import ControlProblem
from ...validation import positive_float
from ..base import RecedingHorizonController, UpdateInfo
from ..loop_state import take
from ..status import UpdateStatus
from .riccati import BackwardPass, box_gains, single_input_backward


@dataclass
class ILQRUpdateInfo(UpdateInfo):
    """What one iLQR update did: :class:`~nvc_pin.control.base.UpdateInfo` and ``mu``, the
    Levenberg-Marquardt regularisation after it."""

    mu: float = float("nan")


class ILQR(RecedingHorizonController):
    """Box-constrained iLQR as receding-horizon feedback.

    Args:
        problem: the finite-horizon problem.
        mode: ``"limited"`` (one backward/forward pass per control step) or ``"unlimited"``.
        max_iterations: cap of iterations per control step in ``"unlimited"`` mode.
        tol: ``"unlimited"`` stops when ``(J_prev - J) / J < tol``.
        mu_init, mu_min, mu_max, mu_factor: Levenberg-Marquardt regularisation of ``Q_uu``
            [cost / unit u^2]; carried between control steps.
        max_backtracks: halvings of the feedforward in the forward pass.
        u_min, u_max: limits (default the robot's).
        U_init: initial plan (N, nu).
        backend: ``"auto"`` (default): the compiled passes (:mod:`nvc_pin.backends.native`, module
            ``ilqr_passes``) when they built, else Python's; ``"python"``: the pure-Python reference;
            ``"compiled"``: the compiled passes, or :class:`~nvc_pin.exceptions.NativeUnavailable`.
            The linearization is the discretization's own (its ``backend``).
    """

    name = "ilqr"
    #: one-input problems use a scalar-algebra backward pass (the general one is the reference)
    fast_single_input = True

    def __init__(
        self,
        problem: ControlProblem,
        mode: Literal["limited", "unlimited"] = "limited",
        *,
        max_iterations: int = 10,
        tol: float = 1e-4,
        mu_init: float = 1e-4,
        mu_min: float = 1e-8,
        mu_max: float = 1e8,
        mu_factor: float = 4.0,
        max_backtracks: int = 8,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        U_init: npt.ArrayLike | None = None,
        backend: str = "auto",
    ):
        check_backend(backend, "ILQR")
        if mode not in ("limited", "unlimited"):
            raise InvalidParameter("mode", mode, "'limited' (one pass per step) or 'unlimited' (iterate)")
        self.mode = mode
        if mode == "unlimited":
            self.name = "ilqr-unlimited"
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise InvalidParameter("max_iterations", max_iterations, "an integer >= 1")
        if int(max_backtracks) != max_backtracks or max_backtracks < 0:
            raise InvalidParameter("max_backtracks", max_backtracks, "an integer >= 0")
        self.max_iterations = int(max_iterations) if mode == "unlimited" else 1
        self.max_backtracks = int(max_backtracks)
        self.tol = positive_float(tol, "tol", allow_zero=True)
        self.mu_init = positive_float(mu_init, "mu_init")
        self.mu_min = positive_float(mu_min, "mu_min")
        self.mu_max = positive_float(mu_max, "mu_max")
        self.mu_factor = positive_float(mu_factor, "mu_factor")
        if self.mu_factor <= 1.0:
            raise InvalidParameter("mu_factor", mu_factor, "a number > 1")
        super().__init__(problem, u_min=u_min, u_max=u_max, U_init=U_init)
        cost = problem.cost_model
        self._manifold = cost.manifold
        nu = problem.robot.nu
        self._luu = np.zeros((nu, nu)) if cost.R_u is None else problem.dt * cost.R_u
        self._weights: dict[int, np.ndarray] = {}  # _cost_weights per horizon
        self._passes = compiled_module(backend, "ILQR", "ilqr_passes")
        # the compiled forward pass integrates semi-implicit Euler itself (exactly that class's step)
        self._native_forward = self._passes is not None and type(problem.discretization) is SemiImplicitEuler
        # it may stop a candidate once its partial running cost exceeds the cost to beat: valid when
        # every running term is >= 0, i.e. a QuadraticCost with Q, R_u positive semi-definite
        R = np.zeros((nu, nu)) if cost.R_u is None else cost.R_u
        self._early_reject = (
            self._native_forward and isinstance(cost, QuadraticCost) and cost.u_ref is None
            and float(np.linalg.eigvalsh(cost.Q).min()) >= 0.0 and float(np.linalg.eigvalsh(R).min()) >= 0.0
        )
        if self._early_reject:
            self._reject_args = (np.ascontiguousarray(cost.x_goal), np.ascontiguousarray(cost.Q),
                                 np.ascontiguousarray(R))

    @property
    def uses_native(self) -> bool:
        """Whether the compiled backward pass (and, under semi-implicit Euler, forward pass) is in use."""
        return self._passes is not None

    def reset(self) -> None:
        super().reset()
        self.mu = self.mu_init

    def loop_memory(self) -> dict:
        """The plan and the regularisation ``mu`` carried to the next step."""
        return {**super().loop_memory(), "mu": self.mu}

    def recall_loop_memory(self, state: dict) -> None:
        self.mu = float(take(state, "mu", (), owner="ILQR"))
        super().recall_loop_memory(state)

    # ------------------------------------------------------------- derivatives
    def linearize(self, x0: np.ndarray, U: np.ndarray):
        """``(J, X, Fx, Fu, lx, lxx)`` along the rollout of ``U``; copies of the core's buffers."""
        p = self.problem
        X, Fx, Fu = p.discretization.rollout_jacobians(x0, U)
        X, Fx, Fu = X.copy(), Fx.copy(), Fu.copy()
        cost = p.cost_model
        J, Gx, _ = cost.total_and_gradients(X, U, p.dt)
        D = cost.manifold.difference_jacobian_batch(cost.x_goal, X)
        W = cost.gain_weights(X, p.dt)
        W = self._cost_weights(X.shape[0]) if W is None else W
        # D^T W D per step as two batched products: O(N n^3) (the three-operand einsum is O(N n^4))
        lxx = W if D is None else np.matmul(np.matmul(D.transpose(0, 2, 1), W), D)
        if not (np.isfinite(J) and np.all(np.isfinite(Fx)) and np.all(np.isfinite(Fu))):
            J = float("inf")
        return float(J), X, Fx, Fu, Gx, lxx

    def _cost_weights(self, K: int) -> np.ndarray:
        """``dt Q`` at the ``K - 1`` running steps and ``P`` at the last, (K, 2nv, 2nv): made once
        per horizon (read only, also returned as ``lxx`` on flat models)."""
        W = self._weights.get(K)
        if W is None:
            cost, dt = self.problem.cost_model, self.problem.dt
            W = np.broadcast_to(dt * cost.Q, (K,) + cost.Q.shape).copy()
            W[-1] = cost.P
            W.flags.writeable = False
            self._weights[K] = W
        return W

    def backward_pass(self, U: np.ndarray, Fx: np.ndarray, Fu: np.ndarray, lx: np.ndarray, lxx: np.ndarray,
                      mu: float, second_order: bool = True) -> BackwardPass | None:
        """The Riccati recursion with the box-QP feedforward; ``None`` when ``Q_uu + mu I`` is not
        positive definite. ``second_order=False`` drops every Hessian (then ``V_x = rho`` and
        ``Q_u = dJ/du`` exactly, and the step is a box-projected gradient step of length ``1/mu``).

        Args:
            U: controls (N, nu) of the linearization; Fx (N, 2nv, 2nv), Fu (N, 2nv, nu): step
                Jacobians; lx (N+1, 2nv), lxx (N+1, 2nv, 2nv): cost derivatives on the tangent
                space (``dt`` included for ``k < N``); mu: regularisation [cost / unit u^2].

        Raises:
            ShapeError: the arrays do not fit ``U`` (N, nu) and the robot's tangent size.
        """
        self._check_linearization(U, Fx, Fu, lx, lxx)
        N, n = lx.shape[0] - 1, lx.shape[1]
        nu = U.shape[1]
        dt = self.problem.dt
        c = self.problem.cost_model
        lu = np.zeros((N, nu)) if c.R_u is None else dt * (U if c.u_ref is None else U - c.u_ref) @ c.R_u
        luu = self._luu if second_order else np.zeros((nu, nu))
        if self._passes is not None:
            return self._backward_native(U, Fx, Fu, lx, lxx, lu, luu, mu, second_order)
        kff, K, Vx, Vxx, Qus = _backward_buffers(N, nu, n, lx[N], lxx[N] if second_order else None)
        lo_all, hi_all = self.u_min - U, self.u_max - U
        eye = mu * np.eye(nu)
        d1 = d2 = 0.0
        vx, vxx = Vx[N], Vxx[N]
        if nu == 1 and second_order and self.fast_single_input:
            return single_input_backward(Fx, Fu, lx, lxx, lu, luu, lo_all, hi_all, mu, kff, K, Vx, Vxx, Qus)
        for k in range(N - 1, -1, -1):
            A, B = Fx[k], Fu[k]
            Qx = lx[k] + A.T @ vx
            Qu = lu[k] + B.T @ vx
            Qus[k] = Qu
            if second_order:
                VA = vxx @ A
                Qxx = lxx[k] + A.T @ VA
                Qux = B.T @ VA
                Quu = luu + B.T @ vxx @ B
            else:
                Qxx = np.zeros((n, n))
                Qux = np.zeros((nu, n))
                Quu = np.zeros((nu, nu))
            gains = box_gains(Quu + eye, Qu, Qux, lo_all[k], hi_all[k], kff[k + 1] if k + 1 < N else None)
            if gains is None:
                return None
            kk, Kk = gains
            kff[k], K[k] = kk, Kk
            d1 += float(kk @ Qu)
            d2 += 0.5 * float(kk @ Quu @ kk)
            KQuu = Kk.T @ Quu
            vx = Qx + KQuu @ kk + Kk.T @ Qu + Qux.T @ kk
            vxx = Qxx + KQuu @ Kk + Kk.T @ Qux + Qux.T @ Kk
            vxx = 0.5 * (vxx + vxx.T)
            Vx[k], Vxx[k] = vx, vxx
        return BackwardPass(k=kff, K=K, Vx=Vx, Vxx=Vxx, Qu=Qus, dV=(d1, d2))

    def _check_linearization(self, U, Fx, Fu, lx, lxx) -> None:
        """Shapes of a linearization along ``U`` (N, nu): ``Fx`` (N, n, n), ``Fu`` (N, n, nu),
        ``lx`` (N+1, n), ``lxx`` (N+1, n, n), ``n = 2 nv``."""
        nu, n = self.problem.robot.nu, self.problem.robot.ndx
        U = np.asarray(U)
        if U.ndim != 2 or U.shape[1] != nu or U.shape[0] < 1:
            raise ShapeError("U", U.shape, f"(N, {nu}) with N >= 1")
        N = U.shape[0]
        for what, arr, shape in (("Fx", Fx, (N, n, n)), ("Fu", Fu, (N, n, nu)), ("lx", lx, (N + 1, n)),
                                 ("lxx", lxx, (N + 1, n, n))):
            if np.shape(arr) != shape:
                raise ShapeError(what, np.shape(arr), str(shape))

    def _backward_native(self, U, Fx, Fu, lx, lxx, lu, luu, mu, second_order) -> BackwardPass | None:
        """:meth:`backward_pass` by the compiled recursion (``ilqr_passes.backward``)."""
        N, n = lx.shape[0] - 1, lx.shape[1]
        nu = U.shape[1]
        kff = np.empty((N, nu))
        K = np.empty((N, nu, n))
        Vx = np.empty((N + 1, n))
        Vxx = np.empty((N + 1, n, n))
        Qus = np.empty((N, nu))
        c = np.ascontiguousarray
        ok, d1, d2 = self._passes.backward(
            c(Fx).reshape(N * n, n), c(Fu).reshape(N * n, nu), c(lx), c(lxx).reshape((N + 1) * n, n), c(lu), c(luu),
            self.u_min - U, self.u_max - U, float(mu), bool(second_order),
            kff, K.reshape(N * nu, n), Vx, Vxx.reshape((N + 1) * n, n), Qus,
        )
        if not ok:
            return None
        return BackwardPass(k=kff, K=K, Vx=Vx, Vxx=Vxx, Qu=Qus, dV=(d1, d2))

    def forward_pass(self, x0: np.ndarray, U: np.ndarray, X: np.ndarray, bp: BackwardPass, alpha: float,
                     J_reject: float = float("inf")):
        """``(U_new, J_new)`` under ``u = clip(u + alpha k + K (x_new (-) x))``; ``J_new = inf``
        when the rollout is not finite.

        Args:
            x0: initial state (nq+nv,); U (N, nu), X (N+1, nq+nv): the linearization's controls
                and states; bp: the backward pass; alpha: feedforward scale in (0, 1].
            J_reject: the cost to beat [cost]. The compiled pass may stop as soon as the partial
                running cost ``sum_{j<=k} dt l_j`` (each term >= 0) exceeds it, and then returns
                ``J_new = inf`` (and NaN in ``U_new`` after the stop): the candidate is rejected
                either way, so decisions do not change. ``inf`` (default) always completes.
        """
        p = self.problem
        if self._native_forward:
            disc = p.discretization
            gen = disc.generated  # the model's generated step, as in every rollout
            N, nu, n = U.shape[0], U.shape[1], bp.K.shape[2]
            Un = np.empty_like(U)
            Xn = np.empty_like(X)
            c = np.ascontiguousarray
            if self._early_reject:
                goal, Q, R = self._reject_args
                J_stop = float(J_reject)
            else:
                goal, Q, R, J_stop = np.zeros(X.shape[1]), np.zeros((n, n)), np.zeros((nu, nu)), float("inf")
            status = self._passes.forward(disc.model, disc.data, disc.B, disc.dt, c(x0), c(U), c(X), c(bp.k),
                                          c(bp.K).reshape(N * nu, n), float(alpha), self.u_min, self.u_max, Un, Xn,
                                          c(goal, dtype=float), Q, R, J_stop, gen.step if gen is not None else 0)
            if status != 0:  # 1: not finite, 2: stopped, the running cost exceeded J_reject
                return Un, float("inf")
            return Un, float(p.trajectory_cost(Xn, Un))
        step = p.discretization.step
        model, nq = self.problem.robot.model, self.problem.robot.nq
        flat = self._manifold.is_flat and nq == self.problem.robot.nv
        lo, hi = self.u_min, self.u_max
        N = U.shape[0]
        Un = np.empty_like(U)
        Xn = np.empty_like(X)
        x = x0.copy()
        Xn[0] = x
        ff = U + alpha * bp.k
        Kq, Kv = bp.K[:, :, : self.problem.robot.nv], bp.K[:, :, self.problem.robot.nv :]
        Xq, Xv = X[:, :nq], X[:, nq:]
        pdiff = pin.difference
        for k in range(N):
            dq = x[:nq] - Xq[k] if flat else pdiff(model, Xq[k], x[:nq])
            u = ff[k] + Kq[k] @ dq + Kv[k] @ (x[nq:] - Xv[k])
            u = np.minimum(np.maximum(u, lo), hi)
            Un[k] = u
            x = step(x, u)
            Xn[k + 1] = x
        if not np.all(np.isfinite(Xn)):
            return Un, float("inf")
        J = p.cost_model.total(Xn, Un, p.dt)
        return Un, float(J) if np.isfinite(J) else float("inf")

    # ---------------------------------------------------------------- control
    def _raise_mu(self) -> bool:
        if self.mu >= self.mu_max:
            return False
        self.mu = min(self.mu_max, max(self.mu_min, self.mu * self.mu_factor))
        return True

    def iterate(self, x0: np.ndarray, U: np.ndarray, J: float, lin=None):
        """One iLQR iteration: ``(U, J, accepted, backtracks, dV)``."""
        J, X, Fx, Fu, lx, lxx = lin if lin is not None else self.linearize(x0, U)
        while True:
            bp = self.backward_pass(U, Fx, Fu, lx, lxx, self.mu)
            if bp is not None:
                break
            if not self._raise_mu():
                return U, J, False, -1, (0.0, 0.0)
        if not np.any(bp.k) and not np.any(bp.K):
            return U, J, False, -1, bp.dV
        alpha = 1.0
        for beta in range(self.max_backtracks + 1):
            Un, Jn = self.forward_pass(x0, U, X, bp, alpha, J_reject=J)
            if np.isfinite(Jn) and Jn < J:
                self.mu = max(self.mu_min, self.mu / self.mu_factor)
                return Un, Jn, True, beta, bp.dV
            alpha *= 0.5
        self._raise_mu()
        return U, J, False, -1, bp.dV

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, ILQRUpdateInfo]:
        """One (``limited``) or several (``unlimited``) iLQR iterations from the shifted plan."""
        info = ILQRUpdateInfo()
        lin = self.linearize(x0, V)
        J = lin[0]
        info.J_default = info.J = J
        if not np.isfinite(J):
            info.status = UpdateStatus.NONFINITE
            return V, info
        U = V
        for it in range(self.max_iterations):
            Un, Jn, ok, beta, dV = self.iterate(x0, U, J, lin if it == 0 else None)
            info.iterations = it + 1
            if not ok:
                if not info.accepted:
                    info.status = UpdateStatus.NO_DECREASE
                break
            info.accepted, info.backtracks = True, beta
            rel = (J - Jn) / max(abs(J), 1e-300)
            U, J = Un, Jn
            info.J = J
            if rel < self.tol:
                break
        info.mu = self.mu
        return U, info


def _backward_buffers(N: int, nu: int, n: int, vx_N: np.ndarray, vxx_N: np.ndarray | None):
    """Zeroed ``k`` (N, nu), ``K`` (N, nu, n), ``V_x`` (N+1, n), ``V_xx`` (N+1, n, n), ``Q_u`` (N, nu),
    with the terminal ``V_x[N]`` and (second order) ``V_xx[N]`` set."""
    kff, K, Qus = np.zeros((N, nu)), np.zeros((N, nu, n)), np.zeros((N, nu))
    Vx, Vxx = np.zeros((N + 1, n)), np.zeros((N + 1, n, n))
    Vx[N] = vx_N
    if vxx_N is not None:
        Vxx[N] = vxx_N
    return kff, K, Vx, Vxx, Qus
