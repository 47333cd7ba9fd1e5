"""NVC's whole update in one compiled call: the compiled twin of the Python loop in
:mod:`nvc_pin.control.nvc`.

Eq. (8) in Sherman-Morrison form with ``alpha_d = -gamma J`` and clipping, and Algorithm I's line
search (with the options ``iterations``, ``iterate="until_fit"``, ``first_step="interpolate"`` and
the step memory), written once in C++ (``nvc_pin/backends/native/algorithm_one.hpp``) over two
rollouts:

* :class:`CompiledFeedbackUpdate`: the closed-loop rollout (:mod:`nvc_pin.control.feedback_rollout`),
  ``feedback_nvc_update`` of the compiled Euler sweeps (``euler_sweeps.cpp``, its pieces in
  ``closed_loop.hpp`` and ``trajectory_cost.hpp``) on the model's generated step and its
  vector-Jacobian product;
* :class:`CompiledOpenUpdate`: the open rollout of a discretization that has the kernel
  (:attr:`~nvc_pin.dynamics.discretization_base.Discretization.open_update`: the hybrid model's
  ``HybridSweeps.nvc_update``), each sensitivity a derivative sweep and the discrete adjoint, each
  candidate a rollout. A candidate is rejected as soon as its running cost so far reaches
  ``J(v) - dJ_min`` (exact: the cost's terms are non-negative, so the rest cannot bring it back; only
  with diagonal weights, where that holds in floating point too).

The settings are bound to the kernel once, when the controller is made;
:func:`compiled_feedback_unavailable` says why a controller cannot have the first.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import NativeUnavailable
from ..ocp.problem import ControlProblem
from .base import UpdateInfo
from .feedback_rollout import FeedbackRollout
from .line_search import StepMemory
from .nvc_settings import NVCSettings
from .status import UpdateStatus

#: the kernel's status codes, in its order
KERNEL_STATUS = (UpdateStatus.OK, UpdateStatus.CONVERGED, UpdateStatus.NO_DECREASE, UpdateStatus.NONFINITE)


def _rule_unavailable(s: NVCSettings) -> str | None:
    """Why these settings are not the update both compiled passes compute (eq. (8) with
    ``alpha_d = -gamma J`` and clipping), or ``None``."""
    if s.saturation != "clip":
        return f"saturation={s.saturation!r}: the compiled update clips"
    if s.variant != "update":
        return f"variant={s.variant!r}: the compiled update is eq. (8) (variant='update')"
    if s.alpha != "gamma":
        return f"alpha={s.alpha!r}: the compiled update takes alpha_d = -gamma J (alpha='gamma')"
    return None


def _sweeps_unavailable(problem: ControlProblem) -> str | None:
    """Why the problem's discretization has no compiled sweeps, or ``None``."""
    disc = problem.discretization
    if disc.native is None:
        return (f"the {disc.name} discretization has no compiled sweeps (NVC_PIN_NATIVE=0, backend='python', "
                "RK4, or no build)")
    return None


def compiled_feedback_unavailable(problem: ControlProblem, settings: NVCSettings) -> str | None:
    """Why the compiled update cannot run for this problem and these settings, or ``None`` when it can."""
    if settings.rollout != "feedback":
        return f"rollout={settings.rollout!r}: the compiled update runs on the feedback rollout"
    reason = _rule_unavailable(settings) or _sweeps_unavailable(problem)
    if reason is not None:
        return reason
    disc = problem.discretization
    if disc.generated is None:
        return (f"the {disc.name} discretization has no generated step (generated=False, or it cannot be "
                "made for this model)")
    if problem.cost_model.native_cost_args() is None:
        return f"the cost ({type(problem.cost_model).__name__}) has no compiled form"
    return None


def compiled_open_unavailable(problem: ControlProblem, settings: NVCSettings) -> str | None:
    """Why the open rollout's compiled pass (``J``, the costates, ``p`` and eq. (8)'s ``w`` in one call,
    :meth:`~nvc_pin.ocp.problem.ControlProblem.evaluate_nvc_update`) cannot run, or ``None``."""
    reason = _rule_unavailable(settings) or _sweeps_unavailable(problem)
    if reason is None and problem.cost_model.native_state_cost_args() is None:
        reason = f"the cost ({type(problem.cost_model).__name__}) has no compiled form without a control cost"
    return reason


def choose_backend(problem: ControlProblem, settings: NVCSettings) -> str:
    """``"compiled"`` or ``"python"`` from ``settings.backend``: ``"auto"`` takes the compiled twin when
    this problem and these settings allow it.

    Raises:
        NativeUnavailable: ``backend="compiled"`` where it cannot run (the message says why).
    """
    if settings.backend == "python":
        return "python"
    unavailable = compiled_feedback_unavailable if settings.rollout == "feedback" else compiled_open_unavailable
    reason = unavailable(problem, settings)
    if reason is None:
        return "compiled"
    if settings.backend == "compiled":
        raise NativeUnavailable(f"NVC backend='compiled' cannot run: {reason}")
    return "python"


def kernel_settings(problem: ControlProblem, settings: NVCSettings, R_inv: np.ndarray, u_min: np.ndarray,
                    u_max: np.ndarray):
    """The kernels' ``FeedbackNvcSettings`` (bound by the compiled Euler sweeps) of a controller."""
    disc, s = problem.discretization, settings
    return disc.native.FeedbackNvcSettings({
        "B": np.ascontiguousarray(disc.B, dtype=float), "lo": np.asarray(u_min, float),
        "hi": np.asarray(u_max, float), "dt": float(problem.dt), "R_inv": np.ascontiguousarray(R_inv, float),
        "gamma": float(s.gamma), "k": float(s.k), "max_backtracks": int(s.max_backtracks),
        "dJ_min": float(s.dJ_min), "iterations": int(s.iterations), "converged_tol": float(s.converged_tol),
        "until_fit": s.iterate == "until_fit",
        "fit_ratio": float(s.fit_ratio), "step_memory": bool(s.step_memory), "grow_ratio": float(s.grow_ratio),
        "interpolate": s.first_step == "interpolate",
    })


def result_info(r, step_memory: bool, memory: StepMemory) -> UpdateInfo:
    """The :class:`UpdateInfo` of a kernel's ``FeedbackNvcResult`` ``r``; with ``step_memory`` and an
    accepted step, ``memory`` takes the kernel's."""
    status = KERNEL_STATUS[r.status]
    info = UpdateInfo(J_default=r.J_default, J=r.J, accepted=bool(r.accepted), backtracks=r.backtracks,
                      iterations=r.iterations, status=status, evaluations=r.evaluations, compiled=True)
    if status == UpdateStatus.NONFINITE:
        return info
    info.beta0 = r.beta0
    if step_memory and r.accepted:
        memory.beta_prev, memory.last_ratio = r.beta_prev, r.last_ratio
        info.decrease_ratio = r.last_ratio
    return info


class CompiledFeedbackUpdate:
    """The whole update of one control step in one call, its settings bound once.

    Args:
        problem: the problem (its discretization must have the compiled sweeps and the generated
            step; its cost a compiled form: :func:`compiled_feedback_unavailable` is ``None``).
        settings: NVC's settings; R_inv: the inverse of the checked metric ``R`` (nu, nu).
        u_min, u_max: the controller's limits (nu,).
        feedback: the controller's feedback rollout (its gains and nominal; the nominal follows each
            accepted trajectory).
        memory: the controller's step memory (read and, with ``step_memory``, updated).
    """

    def __init__(self, problem: ControlProblem, settings: NVCSettings, R_inv: np.ndarray, u_min: np.ndarray,
                 u_max: np.ndarray, feedback: FeedbackRollout, memory: StepMemory):
        disc = problem.discretization
        self.problem, self.feedback, self.memory = problem, feedback, memory
        self._step_memory = bool(settings.step_memory)
        N, nu, nx, n = problem.N, problem.robot.nu, problem.robot.nx, problem.robot.ndx
        #: the accepted trajectory's states, reused: the feedback rollout's update copies them
        self._X = np.empty((N + 1, nx))
        #: before a nominal exists (the first step after a reset): no feedback, ``K = 0`` around any
        #: nominal, so the rollout is the clipped open one, as the Python twin's
        self._no_gains, self._no_nominal = np.zeros((N * nu, n)), np.empty((N + 1, nx))
        self._kernel = disc.native.feedback_nvc_update
        self._model, self._step, self._vjp = problem.robot.model, disc.generated.step, disc.generated.vjp
        self._settings = kernel_settings(problem, settings, R_inv, u_min, u_max)

    def __call__(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """``(plan, info)`` of the update from the measured state ``x0`` (nx,) and the plan ``V`` (N, nu),
        on the feedback rollout's gains and nominal (before the first nominal: no feedback)."""
        fb, memory = self.feedback, self.memory
        N, nu = V.shape
        cost_args = self.problem.cost_model.native_cost_args()  # read per call: the goal may move
        Vout, X, U = np.empty((N, nu)), self._X, np.empty((N, nu))  # the plans are the caller's, X is copied
        c = np.ascontiguousarray
        x0 = c(x0, dtype=float)
        if fb.Xbar is None:
            K, Xbar = self._no_gains, self._no_nominal
            Xbar[:] = x0
        else:
            K, Xbar = c(fb.K).reshape(N * nu, -1), c(fb.Xbar)
        r = self._kernel(self._model, self._step, self._vjp, x0, c(V, dtype=float), K, Xbar, self._settings,
                         cost_args, int(memory.beta_prev), float(memory.last_ratio), Vout, X, U)
        info = result_info(r, self._step_memory, memory)
        if info.status == UpdateStatus.NONFINITE:
            return Vout, info
        fb.update(X, U)
        return U, info


class CompiledOpenUpdate:
    """The whole update of one control step on the open rollout in one call, its settings bound once
    (see the module).

    Args:
        problem: the problem: its discretization has :attr:`open_update` and its cost a compiled form
            without a control cost (:func:`compiled_open_unavailable` is ``None``).
        settings, R_inv, u_min, u_max, memory: as :class:`CompiledFeedbackUpdate`.
        early_rejection: reject a candidate once its running cost reaches ``J(v) - dJ_min`` (exact;
            ``False`` rolls every candidate out to the end, for comparison).
    """

    def __init__(self, problem: ControlProblem, settings: NVCSettings, R_inv: np.ndarray, u_min: np.ndarray,
                 u_max: np.ndarray, memory: StepMemory, early_rejection: bool = True):
        self.problem, self.memory = problem, memory
        self.early_rejection = bool(early_rejection)
        self._step_memory = bool(settings.step_memory)
        self._kernel = problem.discretization.open_update
        if self._kernel is None:
            raise NativeUnavailable(f"the {problem.discretization.name} discretization has no compiled open update")
        self._settings = kernel_settings(problem, settings, R_inv, u_min, u_max)

    def __call__(self, x0: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, UpdateInfo]:
        """``(plan, info)`` of the update from the measured state ``x0`` (nx,) and the plan ``V`` (N, nu)."""
        cost_args = self.problem.cost_model.native_state_cost_args()  # read per call: the goal may move
        if cost_args is None:
            raise NativeUnavailable(f"the compiled NVC update cannot run: the cost "
                                    f"({type(self.problem.cost_model).__name__}) has no compiled form now")
        Vout = np.empty(V.shape)
        memory = self.memory
        r = self._kernel.nvc_update(np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(V, dtype=float),
                                    self._settings, cost_args, int(memory.beta_prev), float(memory.last_ratio),
                                    self.early_rejection, Vout)
        return Vout, result_info(r, self._step_memory, memory)
