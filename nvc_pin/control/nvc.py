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

Algorithm I is written once here, over the rollout's interface (:mod:`nvc_pin.control.rollouts`):
the open and the feedback rollout take every option. Its compiled twin on the feedback rollout
(:mod:`nvc_pin.control.compiled_update`) is chosen once, when the controller is made
(``backend``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter, SolverError
from ..ocp.problem import ControlProblem
from ..validation import as_positive_definite
from .base import RecedingHorizonController, UpdateInfo
from .compiled_update import CompiledFeedbackUpdate, CompiledOpenUpdate, choose_backend
from .feedback_rollout import FeedbackRollout
from .line_search import StepMemory, decrease_ratio, interpolated_beta
from .loop_state import split_prefix, take, with_prefix
from .nvc_settings import NVCSettings
from .rollouts import OpenRollout, Sensitivity
from .saturation import SATURATIONS
from .status import UpdateStatus
from .terminal_policy import TerminalPolicy
from .torque_law import FeedbackTorque


class NVC(RecedingHorizonController):
    """Needle Variation Controller as receding-horizon feedback.

    Args:
        problem: the finite-horizon problem.
        settings: the options below as one :class:`~nvc_pin.control.nvc_settings.NVCSettings`
            (default its defaults); keyword options change single ones (``NVC(problem, gamma=1.0)``).
        u_min, u_max: limits (default the robot's); U_init: the first plan (N, nu).
        terminal_policy: a :class:`~nvc_pin.control.terminal_policy.TerminalPolicy` whose step may
            replace the copy that the receding-horizon shift appends (``rollout="feedback"``).

    Options (keyword only, the fields of :class:`~nvc_pin.control.nvc_settings.NVCSettings`):
        R: metric of the update (nu,) diagonal, (nu, nu) or scalar; positive definite.
        gamma: ``alpha_d = -gamma J(v)`` [1/s], > 0.
        k: backtracking factor in (0, 1) (Algorithm I).
        saturation: ``"clip"`` (paper), ``"stretch"``, ``"scale"`` or ``"qp"``. When the QP
            backend fails on an update, that update falls back to clipping and
            ``last_info.qp_fallback`` says why.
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
            the iterations are spent where the model is poor (a swing-up).
        fit_ratio: see ``iterate``, in (0, 1].
        first_step: ``"full"`` (Algorithm I: ``beta = 0, 1, 2, ...``) or ``"interpolate"``: when
            the first candidate fails, the next ``beta`` is the one the parabola through ``J``,
            eq. (12)'s slope and the failed candidate's cost points at
            (:func:`interpolated_beta`), then halvings again; the acceptance test is Algorithm I's.
        rollout: ``"open"`` (the paper: ``x[k+1] = F(x_k, v_k)``) or ``"feedback"``: the
            pre-stabilised rollout ``u_k = sat(v_k + K_k (x_k (-) xbar_k))`` around the last
            nominal trajectory (:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`);
            eq. (8) and Algorithm I then act on the feedforward ``v`` with ``p_k = (dJ/dv_k)/dt``
            (control cost included). Flat robots only.
        feedback_weight: the feedback gains' control weight ``W`` [cost / (unit u^2 s)]
            (``rollout="feedback"``); larger is gentler feedback.
        gain_every: control steps between two gain updates (``rollout="feedback"``).
        backend: ``"auto"`` (default), ``"python"`` or ``"compiled"``: which twin of the update runs,
            chosen once here (:attr:`backend`). ``"python"`` is the reference throughout: the Python
            loop, and on the feedback rollout its Python twin (stepped in Python, costates from the
            step Jacobians); ``"auto"`` runs the Python loop, over the compiled rollout pieces, only
            where the compiled update lacks an option. ``"compiled"`` raises
            :class:`~nvc_pin.exceptions.NativeUnavailable` with the reason when this problem and these
            settings have no compiled twin (:mod:`~nvc_pin.control.compiled_update`).

    Raises:
        NativeUnavailable: ``backend="compiled"`` where the compiled update cannot run.
    """

    name = "nvc"

    def __init__(self, problem: ControlProblem, settings: NVCSettings | None = None, *,
                 u_min: npt.ArrayLike | None = None, u_max: npt.ArrayLike | None = None,
                 U_init: npt.ArrayLike | None = None, terminal_policy: TerminalPolicy | None = None, **options):
        self.settings = s = NVCSettings.of(settings, **options)
        nu = problem.robot.nu
        self._feedback: FeedbackRollout | None = None
        self.R = as_positive_definite(s.R, nu, "R")
        self.R_inv = np.linalg.inv(self.R)
        self.memory = StepMemory()
        super().__init__(problem, u_min=u_min, u_max=u_max, U_init=U_init)
        if terminal_policy is not None and s.rollout != "feedback":
            raise InvalidParameter("terminal_policy", type(terminal_policy).__name__,
                                   "None with rollout='open' (the policy extends the pre-stabilised rollout)")
        if s.rollout == "feedback":
            self._feedback = FeedbackRollout(problem, self.u_min, self.u_max, s.feedback_weight, s.gain_every,
                                             backend="python" if s.backend == "python" else "auto",
                                             terminal_policy=terminal_policy)
        self._backend = choose_backend(problem, s)
        compiled = self._backend == "compiled"
        #: the rollout Algorithm I acts on (:mod:`~nvc_pin.control.rollouts`)
        self._rollout = self._feedback if self._feedback is not None else \
            OpenRollout(problem, compiled, self.R_inv, s.gamma, self.u_min, self.u_max)
        #: the compiled twin of the whole update (None: the Python loop): on the feedback rollout, and on
        #: the open rollout of a discretization with the kernel (the hybrid model)
        self._compiled = None
        if compiled and self._feedback is not None:
            self._compiled = CompiledFeedbackUpdate(problem, s, self.R_inv, self.u_min, self.u_max, self._feedback,
                                                    self.memory)
        elif compiled and problem.discretization.open_update is not None:
            self._compiled = CompiledOpenUpdate(problem, s, self.R_inv, self.u_min, self.u_max, self.memory)
        self._qp = None
        if s.saturation == "qp":
            from .box_qp import BoxQP

            self._qp = BoxQP(problem.N, nu, self.R, s.qp_solver)

    @property
    def compiled_update(self):
        """The compiled twin of the whole update that :meth:`improve` calls
        (:class:`~nvc_pin.control.compiled_update.CompiledFeedbackUpdate` or
        :class:`~nvc_pin.control.compiled_update.CompiledOpenUpdate`), or ``None`` (the Python loop)."""
        return self._compiled

    @property
    def backend(self) -> str:
        """Which implementation of the update runs, chosen once when the controller is made:
        ``"compiled"`` (on the feedback rollout, and on the open rollout of the hybrid model, the whole
        update is one compiled call, :mod:`~nvc_pin.control.compiled_update`; on other open rollouts
        the costates and eq. (8) are one compiled pass, the line search rolls out in compiled loops)
        or ``"python"`` (the Python loop below, the reference)."""
        return self._backend

    # --------------------------------------------------------------- eq. (8)
    def reset(self) -> None:
        """Forget the plan and the step memory."""
        super().reset()
        self.memory.forget()
        if self._feedback is not None:
            self._feedback.reset()

    def shift(self) -> None:
        """The shifted plan (and, with the feedback rollout, its nominal and gains, and the terminal
        policy's appended step)."""
        super().shift()
        if self._feedback is not None:
            self._feedback.shift(self.plan)

    def loop_memory(self) -> dict:
        """The plan, the step memory (``beta_prev``, ``last_ratio``) and the feedback rollout's
        nominal and gains (``feedback.*``, :meth:`FeedbackRollout.snapshot`)."""
        memory = {**super().loop_memory(), "beta_prev": float(self.memory.beta_prev),
                  "last_ratio": self.memory.last_ratio}
        if self._feedback is not None:
            memory.update(with_prefix("feedback", self._feedback.snapshot()))
        return memory

    def recall_loop_memory(self, state: dict) -> None:
        if self._feedback is not None:
            self._feedback.restore(split_prefix("feedback", state))
        self.memory.beta_prev = int(take(state, "beta_prev", (), owner="NVC"))
        self.memory.last_ratio = float(take(state, "last_ratio", (), owner="NVC"))
        super().recall_loop_memory(state)

    @property
    def feedback(self) -> FeedbackRollout | None:
        """The pre-stabilised rollout (``rollout="feedback"``), else ``None``."""
        return self._feedback

    def between_updates(self, samples: int = 1, delay: int = 0):
        """The torque law between the last update and the next (:mod:`~nvc_pin.control.torque_law`).

        On the feedback rollout with a nominal: the rollout's own law
        ``u_i(x) = clip(v_j + K_j (x (-) xbar(s_i)), u_min, u_max)`` at ``samples`` torque samples per
        update period (:class:`~nvc_pin.control.torque_law.FeedbackTorque`); at ``s = 0`` on the
        nominal it is the control the update returned. ``delay`` periods after the update it reads
        the plan ``delay`` periods on. Otherwise (the open rollout, no nominal yet, or an update
        whose rollout was not finite, which left the plan bare of its feedback) a zero-order hold of
        the control returned (:meth:`RecedingHorizonController.between_updates`).

        Raises:
            InvalidParameter: before the first call, a count out of range, or a delay beyond the plan.
        """
        fb = self._feedback
        stale = self.last_info.status == UpdateStatus.NONFINITE and fb is not None and not fb.fixed_nominal
        if fb is None or fb.Xbar is None or stale:
            return super().between_updates(samples, delay)
        if self.last_control is None:
            return super().between_updates(samples, delay)  # raises: no update yet
        return FeedbackTorque(self.problem.robot.model, self.problem.cost_model.manifold, self.plan, fb.K, fb.Xbar,
                              samples, self.u_min, self.u_max, self.steps_per_update, delay)

    def alpha_d(self, J: float, p: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Desired sensitivity per step (N,): ``-gamma J`` or eq. (16)."""
        if self.settings.alpha == "gamma":
            return np.full(p.shape[0], -self.settings.gamma * J)
        return -(np.einsum("ki,ki->k", p, V) + np.einsum("ki,ki->k", p, p) + 1.0)

    def direction(self, sol: Sensitivity, V: np.ndarray) -> np.ndarray:
        """The update ``w`` (N, nu) of eq. (8) (or (15)), before saturation."""
        p = sol.p
        a = self.alpha_d(sol.J, p, V)
        Rp = p @ self.R_inv  # R^-1 p per row (R symmetric)
        s = 1.0 + np.einsum("ki,ki->k", p, Rp)
        if self.settings.variant == "update":
            return (a / s)[:, None] * Rp
        # eq. (15): w = -(Lambda + R)^-1 (R v - alpha_d p) = -(v - alpha_d R^-1 p) + R^-1 p (p^T (...)) / s
        x = V @ self.R - a[:, None] * p
        Rx = x @ self.R_inv
        return -(Rx - Rp * (np.einsum("ki,ki->k", p, Rx) / s)[:, None])

    def _direction_and_decrease(self, sol: Sensitivity, U: np.ndarray, info: UpdateInfo):
        """``(w, sat, predicted)``: eq. (8)'s update (or the box QP's), the saturation that applies
        it and the first-order decrease ``-dt sum_k p_k^T (sat(v + w) - v)_k`` (eq. (12))."""
        lo, hi = self.u_min, self.u_max
        J, p = sol.J, sol.p
        w = None
        if self._qp is not None:
            try:
                w = self._qp.solve(p, self.alpha_d(J, p, U), U, lo, hi)
            except SolverError as exc:  # keep the loop alive: this update uses clipping (reported)
                info.qp_fallback = str(exc)
            sat = SATURATIONS["clip"]
        if w is None:
            w = self.direction(sol, U)
            sat = SATURATIONS[self.settings.saturation if self._qp is None else "clip"]
        predicted = -self.problem.dt * float(np.einsum("ki,ki->", p, sat(U, w, 1.0, lo, hi) - U))
        return w, sat, predicted

    def _first_beta(self, info: UpdateInfo) -> int:
        """Algorithm I's ``beta = 0``, or with the step memory the trust-region start."""
        beta0 = 0
        if self.settings.step_memory:
            beta0 = self.memory.first_beta(self.settings.grow_ratio)
        info.beta0 = beta0
        return beta0

    def _remember(self, beta: int, ratio: float, info: UpdateInfo) -> None:
        """The step memory: the accepted ``beta`` and its actual / predicted decrease
        (:func:`decrease_ratio`, eq. (12))."""
        if self.settings.step_memory and beta >= 0:
            self.memory.last_ratio, self.memory.beta_prev = ratio, beta
            info.decrease_ratio = ratio

    def improve(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """Algorithm I from the default ``V``: the compiled twin (:attr:`backend`) or the Python loop."""
        if self._compiled is not None:
            return self._compiled(x0, V)
        return self._algorithm_one(x0, V)

    def _algorithm_one(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """Eq. (8) and Algorithm I on the rollout (:mod:`~nvc_pin.control.rollouts`), ``iterations``
        times: ``u = sat(v + k^beta w)`` for ``beta = beta0, beta0 + 1, ...`` (``first_step="interpolate"``:
        the second ``beta`` from :func:`interpolated_beta`) until ``J(v) - J(u) > dJ_min``; each
        iteration's costates reuse the accepted candidate's rollout. ``iterate="until_fit"`` stops once an
        accepted step achieved ``fit_ratio`` of its first-order predicted decrease (eq. (12))."""
        s, rollout = self.settings, self._rollout
        info = UpdateInfo()
        lo, hi = self.u_min, self.u_max
        sens = rollout.sensitivity(x0, V)
        info.J_default = info.J = sens.J
        if not (np.isfinite(sens.J) and np.isfinite(sens.p).all()):
            info.status = UpdateStatus.NONFINITE
            return V, info
        kept = sens.trajectory
        for it in range(s.iterations):
            J = sens.J
            if sens.step is not None:  # eq. (8) from the compiled pass
                (w, predicted), sat = sens.step, SATURATIONS["clip"]
            else:
                w, sat, predicted = self._direction_and_decrease(sens, V, info)
            info.iterations = it + 1
            # below the floating-point resolution of J no line search can confirm a decrease
            if not predicted > s.converged_tol * abs(J):
                info.status = UpdateStatus.CONVERGED if not info.accepted else UpdateStatus.OK
                break
            beta0 = self._first_beta(info)
            beta, found = beta0, None
            while beta <= s.max_backtracks:
                step = s.k**beta
                Vc = sat(V, w, step, lo, hi)
                info.evaluations += 1
                candidate = rollout.cost(x0, Vc, beta == beta0)
                if np.isfinite(candidate.J) and J - candidate.J > s.dJ_min:
                    found = candidate
                    break
                interpolate = s.first_step == "interpolate" and beta == beta0
                beta = interpolated_beta(J, predicted, step, candidate.J, s.k, beta + 1) if interpolate else beta + 1
            if found is None:
                info.status = UpdateStatus.NO_DECREASE if not info.accepted else UpdateStatus.OK
                break
            ratio = decrease_ratio(sens.p, self.problem.dt, Vc, V, J, found.J)
            self._remember(beta, ratio, info)
            V, kept = Vc, found
            info.J, info.accepted, info.backtracks = found.J, True, beta
            if it + 1 == s.iterations or (s.iterate == "until_fit" and ratio >= s.fit_ratio):
                break  # the last iteration, or the first-order model held on this step
            sens = rollout.sensitivity(x0, V, found)
            if not (np.isfinite(sens.J) and np.isfinite(sens.p).all()):
                break  # no finite direction from here: keep the accepted plan
        return rollout.accept(V, kept), info
