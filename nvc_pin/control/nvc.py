"""The Needle Variation Controller (Section III, eq. (8), Algorithm I).

At each control step, from the default control ``v`` (the shifted plan):

1. one forward sweep with derivatives and the discrete adjoint give ``J(v)`` and
   ``p_k = h^T rho`` (:class:`~nvc_pin.ocp.problem.ControlProblem`);
2. eq. (8): ``w_k = alpha_d (Lambda_k + R)^-1 p_k`` with ``Lambda_k = p_k p_k^T`` and
   ``alpha_d = -gamma J(v)``; by Sherman-Morrison
   ``(Lambda + R)^-1 p = R^-1 p / (1 + p^T R^-1 p)``, no matrix inverse;
3. Algorithm I: ``u = sat(v + k^beta w)``, ``beta = 0, 1, ...`` until
   ``J(v) - J(u) > dJ_min``; without decrease ``v`` is kept.

Options: the saturations of Proposition 2 (``clip``, ``stretch``, ``scale``) or the exact
box-constrained update ``qp`` (:mod:`nvc_pin.control.box_qp`); the variant (15) that
penalises ``|u|`` instead of ``|w|``, with ``alpha_d`` from (16) (``alpha="eq16"``), which
equals steepest descent (14) when ``R = I`` (Propositions 3, 4); and ``rollout="feedback"``, which
runs all of it on a pre-stabilised rollout (:mod:`nvc_pin.control.feedback_rollout`) so that
the controller follows a plant that differs from its model.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter, SolverError
from ..ocp.problem import AdjointSolution, ControlProblem
from ..validation import as_positive_definite, check_count, positive_float
from .base import RecedingHorizonController, UpdateInfo, check_unit_interval
from .feedback_rollout import FeedbackRollout
from .line_search import check_iteration_options, decrease_ratio, interpolated_beta
from .saturation import SATURATIONS

ROLLOUTS = ("open", "feedback")
#: the statuses of the compiled update on the feedback rollout, by its code
COMPILED_STATUS = ("ok", "converged", "no_decrease", "nonfinite")


class NVC(RecedingHorizonController):
    """Needle Variation Controller as receding-horizon feedback.

    Args:
        problem: the finite-horizon problem.
        R: metric of the update (nu,) diagonal, (nu, nu) or scalar; positive definite.
        gamma: ``alpha_d = -gamma J(v)`` [1/s], > 0.
        k: backtracking factor in (0, 1) (Algorithm I).
        u_min, u_max: limits (default the robot's).
        saturation: ``"clip"`` (paper), ``"stretch"``, ``"scale"`` or ``"qp"``. When the QP
            backend fails on an update, that update falls back to clipping and
            ``last_info.extra["qp_fallback"]`` says why.
        variant: ``"update"`` (eq. (8), penalise ``|w|``) or ``"control"`` (eq. (15),
            penalise ``|u|``).
        alpha: ``"gamma"`` (``-gamma J``) or ``"eq16"`` (per step, eq. (16)).
        max_backtracks: line-search reductions before giving up.
        dJ_min: required decrease ``J(v) - J(u)`` [cost], >= 0.
        iterations: NVC iterations per control step.
        qp_solver: qpsolvers backend of ``saturation="qp"``.
        step_memory: start each line search near the last accepted ``beta_prev`` instead of
            Algorithm I's ``beta = 0``: at ``beta_prev - 1`` (one step longer) when the last
            accepted step achieved at least ``grow_ratio`` of its first-order predicted
            decrease ``-dt sum_k p_k^T (u_k - v_k)`` (eq. (12)), else at ``beta_prev`` (a
            trust-region rule). Fewer cost evaluations when the full step is usually too
            long; the acceptance test is Algorithm I's, so still only decreases are accepted.
        grow_ratio: see ``step_memory``; ``0`` always tries one step longer.
        converged_tol: skip the line search when the predicted first-order decrease of the
            full step is below ``converged_tol * J`` (nothing measurable to gain).
        iterate: ``"always"`` runs all ``iterations``; ``"until_fit"`` stops once an accepted step
            achieved at least ``fit_ratio`` of its first-order predicted decrease (eq. (12)): the
            linear model behind eq. (8) held, so the rest is left to the next control step, and
            the iterations are spent where the model is poor (a swing-up). ``rollout="feedback"`` only.
        fit_ratio: see ``iterate``, in (0, 1].
        first_step: ``"full"`` (Algorithm I: ``beta = 0, 1, 2, ...``) or ``"interpolate"``: when
            the first candidate fails, the next ``beta`` is the one the parabola through ``J``,
            eq. (12)'s slope and the failed candidate's cost points at
            (:func:`interpolated_beta`), then halvings again; the acceptance test is Algorithm I's.
            ``rollout="feedback"`` only.
        rollout: ``"open"`` (the paper: ``x[k+1] = F(x_k, v_k)``) or ``"feedback"``: the
            pre-stabilised rollout ``u_k = sat(v_k + K_k (x_k (-) xbar_k))`` around the last
            nominal trajectory (:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`);
            eq. (8) and Algorithm I then act on the feedforward ``v`` with ``p_k = (dJ/dv_k)/dt``
            (control cost included). Flat robots only.
        feedback_weight: the feedback gains' control weight ``W`` [cost / (unit u^2 s)]
            (``rollout="feedback"``); larger is gentler feedback.
        gain_every: control steps between two gain updates (``rollout="feedback"``).
    """

    name = "nvc"

    def __init__(
        self,
        problem: ControlProblem,
        R: npt.ArrayLike = 0.2,
        gamma: float = 0.1,
        k: float = 0.5,
        u_min: npt.ArrayLike | None = None,
        u_max: npt.ArrayLike | None = None,
        saturation: str = "clip",
        variant: str = "update",
        alpha: str = "gamma",
        max_backtracks: int = 12,
        dJ_min: float = 0.0,
        iterations: int = 1,
        qp_solver: str = "proxqp",
        converged_tol: float = 1e-12,
        iterate: str = "always",
        fit_ratio: float = 0.5,
        first_step: str = "full",
        step_memory: bool = False,
        grow_ratio: float = 0.0,
        U_init: npt.ArrayLike | None = None,
        rollout: str = "open",
        feedback_weight: npt.ArrayLike = 20.0,
        gain_every: int = 1,
    ):
        nu = problem.robot.nu
        if rollout not in ROLLOUTS:
            raise InvalidParameter("rollout", rollout, f"one of {list(ROLLOUTS)}")
        self.rollout = rollout
        self._feedback: FeedbackRollout | None = None
        self.R = as_positive_definite(R, nu, "R")
        self.R_inv = np.linalg.inv(self.R)
        self.gamma = positive_float(gamma, "gamma")
        self.k = check_unit_interval("k", k)
        if saturation not in (*SATURATIONS, "qp"):
            raise InvalidParameter("saturation", saturation, f"one of {[*SATURATIONS, 'qp']}")
        if variant not in ("update", "control"):
            raise InvalidParameter("variant", variant, "'update' (eq. (8)) or 'control' (eq. (15))")
        if alpha not in ("gamma", "eq16"):
            raise InvalidParameter("alpha", alpha, "'gamma' or 'eq16'")
        self.saturation, self.variant, self.alpha = saturation, variant, alpha
        self.max_backtracks = check_count("max_backtracks", max_backtracks, 0)
        self.iterations = check_count("iterations", iterations, 1)
        self.dJ_min = positive_float(dJ_min, "dJ_min", allow_zero=True)
        self.qp_solver = qp_solver
        self.converged_tol = positive_float(converged_tol, "converged_tol", allow_zero=True)
        self.iterate, self.first_step, self.fit_ratio = check_iteration_options(iterate, first_step, fit_ratio, rollout)
        self.step_memory = bool(step_memory)
        self.grow_ratio = positive_float(grow_ratio, "grow_ratio", allow_zero=True)
        self._beta_prev = 0
        self._last_ratio = 1.0
        super().__init__(problem, u_min, u_max, U_init)
        if rollout == "feedback":
            self._feedback = FeedbackRollout(problem, self.u_min, self.u_max, feedback_weight, gain_every)
        self._qp = None
        #: eq. (8) with alpha_d = -gamma J and clipping: the compiled update applies when it builds
        self._fast = saturation == "clip" and variant == "update" and alpha == "gamma" and rollout == "open"
        #: the same setting on the feedback rollout: one compiled call per update when it builds
        #: (``False``: the Python loop over the same rollouts, the reference)
        self.use_compiled_update = True
        self._compiled_feedback = (saturation == "clip" and variant == "update" and alpha == "gamma"
                                   and rollout == "feedback")
        if saturation == "qp":
            from .box_qp import BoxQP

            self._qp = BoxQP(problem.N, nu, self.R, qp_solver)

    # --------------------------------------------------------------- eq. (8)
    def reset(self) -> None:
        """Forget the plan and the step memory."""
        super().reset()
        self._beta_prev = 0
        self._last_ratio = 1.0
        if self._feedback is not None:
            self._feedback.reset()

    def shift(self) -> None:
        """The shifted plan (and, with the feedback rollout, its nominal and gains)."""
        super().shift()
        if self._feedback is not None:
            self._feedback.shift()

    @property
    def feedback(self) -> FeedbackRollout | None:
        """The pre-stabilised rollout (``rollout="feedback"``), else ``None``."""
        return self._feedback

    def alpha_d(self, J: float, p: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Desired sensitivity per step (N,): ``-gamma J`` or eq. (16)."""
        if self.alpha == "gamma":
            return np.full(p.shape[0], -self.gamma * J)
        return -(np.einsum("ki,ki->k", p, V) + np.einsum("ki,ki->k", p, p) + 1.0)

    def direction(self, sol: AdjointSolution, V: np.ndarray) -> np.ndarray:
        """The update ``w`` (N, nu) of eq. (8) (or (15)), before saturation."""
        p = sol.p
        a = self.alpha_d(sol.J, p, V)
        Rp = p @ self.R_inv  # R^-1 p per row (R symmetric)
        s = 1.0 + np.einsum("ki,ki->k", p, Rp)
        if self.variant == "update":
            return (a / s)[:, None] * Rp
        # eq. (15): w = -(Lambda + R)^-1 (R v - alpha_d p) = -(v - alpha_d R^-1 p) + R^-1 p (p^T (...)) / s
        x = V @ self.R - a[:, None] * p
        Rx = x @ self.R_inv
        return -(Rx - Rp * (np.einsum("ki,ki->k", p, Rx) / s)[:, None])

    def _direction_and_decrease(self, sol: AdjointSolution, U: np.ndarray, info: UpdateInfo):
        """``(w, sat, predicted)``: eq. (8)'s update (or the box QP's), the saturation that applies
        it and the first-order decrease ``-dt sum_k p_k^T (sat(v + w) - v)_k`` (eq. (12))."""
        lo, hi = self.u_min, self.u_max
        J, p = sol.J, sol.p
        w = None
        if self._qp is not None:
            try:
                w = self._qp.solve(p, self.alpha_d(J, p, U), U, lo, hi)
            except SolverError as exc:  # keep the loop alive: this update uses clipping (reported)
                info.extra["qp_fallback"] = str(exc)
            sat = SATURATIONS["clip"]
        if w is None:
            w = self.direction(sol, U)
            sat = SATURATIONS[self.saturation if self._qp is None else "clip"]
        predicted = -self.problem.dt * float(np.einsum("ki,ki->", p, sat(U, w, 1.0, lo, hi) - U))
        return w, sat, predicted

    def _first_beta(self, info: UpdateInfo) -> int:
        """Algorithm I's ``beta = 0``, or with the step memory the trust-region start."""
        beta0 = 0
        if self.step_memory:
            grow = self._last_ratio >= self.grow_ratio
            beta0 = max(0, self._beta_prev - 1) if grow else self._beta_prev
        info.extra["beta0"] = beta0
        return beta0

    def _remember(self, beta: int, ratio: float, info: UpdateInfo) -> None:
        """The step memory: the accepted ``beta`` and its actual / predicted decrease
        (:func:`decrease_ratio`, eq. (12))."""
        if self.step_memory and beta >= 0:
            self._last_ratio, self._beta_prev = ratio, beta
            info.extra["decrease_ratio"] = ratio

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """Algorithm I from the default ``V``."""
        if self._feedback is not None:
            return self._improve_on_feedback_rollout(x0, V)
        info = UpdateInfo()
        U = V
        lo, hi = self.u_min, self.u_max
        for it in range(self.iterations):
            # the paper's setting (eq. (8), alpha_d = -gamma J, clipping) in one compiled pass
            fast = self._fast and self.problem.evaluate_nvc_update(x0, U, self.R_inv, self.gamma, lo, hi)
            if fast:
                J, p, w, predicted = fast
            else:
                sol = self.problem.evaluate_adjoint(x0, U)
                J, p = sol.J, sol.p
            if it == 0:
                info.J_default = J
            if not (np.isfinite(J) and np.isfinite(p).all()):
                info.status = "nonfinite"
                info.J = J
                return V, info
            if fast:
                sat = SATURATIONS["clip"]
            else:
                w, sat, predicted = self._direction_and_decrease(sol, U, info)
            Uc = U
            # below the floating-point resolution of J no line search can confirm a decrease
            if not predicted > self.converged_tol * abs(J):
                info.iterations = it + 1
                info.J = J
                info.status = "converged" if not info.accepted else "ok"
                break
            beta0 = self._first_beta(info)
            # the compiled update by vector-Jacobian products needs no derivative sweep to remember
            speculate = False if (fast and self.problem.discretization.uses_generated) else None
            U_new, J_new, beta = self.line_search(
                x0, Uc, J, lambda s, sat=sat, Uc=Uc, w=w, lo=lo, hi=hi: sat(Uc, w, s, lo, hi), self.k, self.max_backtracks,
                self.dJ_min, beta0, speculate,
            )
            if self.step_memory and beta >= 0:
                self._remember(beta, decrease_ratio(p, self.problem.dt, U_new, Uc, J, J_new), info)
            info.extra["evaluations"] = info.extra.get("evaluations", 0) + self.evaluations
            info.iterations = it + 1
            info.J = J_new
            if beta < 0:
                info.status = "no_decrease" if not info.accepted else "ok"
                break
            info.accepted = True
            info.backtracks = beta
            U = U_new
        return U, info

    def _compiled_feedback_result(self, V_new: np.ndarray, X: np.ndarray, U: np.ndarray, record: tuple):
        """``(plan, info)`` of the compiled update on the feedback rollout (the nominal updated)."""
        status, J_default, J, iterations, accepted, backtracks, evaluations, beta_prev, ratio, beta0 = record
        info = UpdateInfo(J_default=J_default, J=J, accepted=bool(accepted), backtracks=backtracks,
                          iterations=iterations, status=COMPILED_STATUS[status])
        info.extra.update(evaluations=evaluations, compiled=True)
        if info.status == "nonfinite":
            return V_new, info
        info.extra["beta0"] = beta0
        if self.step_memory and accepted:
            self._beta_prev, self._last_ratio = beta_prev, ratio
            info.extra["decrease_ratio"] = ratio
        self._feedback.update(X, U)
        return U, info

    def _improve_on_feedback_rollout(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """Algorithm I on the pre-stabilised rollout: eq. (8) updates the feedforward ``V``, every
        cost is that of the closed-loop rollout; returns its applied controls as the plan. The next
        iteration's costates reuse the accepted candidate's rollout."""
        fb = self._feedback
        if self._compiled_feedback and self.use_compiled_update:
            options = dict(R_inv=self.R_inv, gamma=self.gamma, k=self.k, max_backtracks=self.max_backtracks,
                           dJ_min=self.dJ_min, iterations=self.iterations, converged_tol=self.converged_tol,
                           until_fit=self.iterate == "until_fit", fit_ratio=self.fit_ratio,
                           step_memory=self.step_memory, grow_ratio=self.grow_ratio,
                           interpolate=self.first_step == "interpolate")
            out = fb.compiled_nvc_update(x0, V, options, (self._beta_prev, self._last_ratio))
            if out is not None:
                return self._compiled_feedback_result(*out)
        info = UpdateInfo()
        lo, hi = self.u_min, self.u_max
        sol, U = fb.adjoint(x0, V)
        info.J_default = info.J = sol.J
        if not (np.isfinite(sol.J) and np.isfinite(sol.p).all()):
            info.status = "nonfinite"
            return V, info
        X = sol.X
        evaluations = 0
        for it in range(self.iterations):
            J = sol.J
            w, sat, predicted = self._direction_and_decrease(sol, V, info)
            info.iterations = it + 1
            if not predicted > self.converged_tol * abs(J):
                info.status = "converged" if not info.accepted else "ok"
                break
            beta0 = self._first_beta(info)
            beta, found = beta0, None
            while beta <= self.max_backtracks:
                step = self.k**beta
                Vc = sat(V, w, step, lo, hi)
                evaluations += 1
                candidate = fb.cost(x0, Vc)
                if np.isfinite(candidate.J) and J - candidate.J > self.dJ_min:
                    found = candidate
                    break
                interpolate = self.first_step == "interpolate" and beta == beta0
                beta = interpolated_beta(J, predicted, step, candidate.J, self.k, beta + 1) if interpolate else beta + 1
            if found is None:
                info.status = "no_decrease" if not info.accepted else "ok"
                break
            ratio = decrease_ratio(sol.p, self.problem.dt, Vc, V, J, found.J)
            self._remember(beta, ratio, info)
            V, X, U = Vc, found.X, found.U
            info.J, info.accepted, info.backtracks = found.J, True, beta
            if it + 1 == self.iterations or (self.iterate == "until_fit" and ratio >= self.fit_ratio):
                break  # the last iteration, or the first-order model held on this step
            sol, _ = fb.adjoint(x0, V, found)
        info.extra["evaluations"] = evaluations
        fb.update(X, U)
        return U, info
