"""NVC's update on the pre-stabilised rollout in one compiled call: the compiled twin of the
Python loop in :mod:`nvc_pin.control.nvc`.

Eq. (8) in Sherman-Morrison form with ``alpha_d = -gamma J`` and clipping, and Algorithm I's line
search (with the options ``iterations``, ``iterate="until_fit"``, ``first_step="interpolate"`` and
the step memory), every cost that of the closed-loop rollout
(:mod:`nvc_pin.control.feedback_rollout`), run by ``feedback_nvc_update`` of the compiled Euler
sweeps (``nvc_pin/backends/native/euler_sweeps.cpp``) on the model's generated step and its
vector-Jacobian product. The settings are bound to the kernel once, when the controller is made
(:class:`CompiledFeedbackUpdate`); :func:`compiled_feedback_unavailable` says why a controller
cannot have it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exceptions import NativeUnavailable
from ..ocp.problem import ControlProblem
from .nvc_settings import NVCSettings
from .status import UpdateStatus

#: the kernel's status codes, in its order
KERNEL_STATUS = (UpdateStatus.OK, UpdateStatus.CONVERGED, UpdateStatus.NO_DECREASE, UpdateStatus.NONFINITE)


def compiled_feedback_unavailable(problem: ControlProblem, settings: NVCSettings) -> str | None:
    """Why the compiled update cannot run for this problem and these settings, or ``None`` when it can."""
    s = settings
    if s.rollout != "feedback":
        return f"rollout={s.rollout!r}: the compiled update runs on the feedback rollout"
    if s.saturation != "clip":
        return f"saturation={s.saturation!r}: the compiled update clips"
    if s.variant != "update":
        return f"variant={s.variant!r}: the compiled update is eq. (8) (variant='update')"
    if s.alpha != "gamma":
        return f"alpha={s.alpha!r}: the compiled update takes alpha_d = -gamma J (alpha='gamma')"
    disc = problem.discretization
    if disc.native is None:
        return f"the {disc.name} discretization has no compiled sweeps (NVC_PIN_NATIVE=0, native=False, or no build)"
    if disc.generated is None:
        return (f"the {disc.name} discretization has no generated step (generated=False, or it cannot be "
                "made for this model)")
    if problem.cost_model.native_cost_args() is None:
        return f"the cost ({type(problem.cost_model).__name__}) has no compiled form"
    return None


def compiled_open_unavailable(problem: ControlProblem, settings: NVCSettings) -> str | None:
    """Why the open rollout's compiled pass (``J``, the costates, ``p`` and eq. (8)'s ``w`` in one call,
    :meth:`~nvc_pin.ocp.problem.ControlProblem.evaluate_nvc_update`) cannot run, or ``None``."""
    s = settings
    if s.saturation != "clip" or s.variant != "update" or s.alpha != "gamma":
        return (f"saturation={s.saturation!r}, variant={s.variant!r}, alpha={s.alpha!r}: the compiled pass is "
                "eq. (8) with alpha_d = -gamma J and clipping")
    if problem.backend == "python":
        return (f"the {problem.discretization.name} discretization has no compiled sweeps (NVC_PIN_NATIVE=0, "
                "native=False, RK4, or no build)")
    if problem.cost_model.native_state_cost_args() is None:
        return f"the cost ({type(problem.cost_model).__name__}) has no compiled form without a control cost"
    return None


def choose_backend(problem: ControlProblem, settings: NVCSettings) -> str:
    """``"compiled"`` or ``"python"`` from ``settings.backend``: ``"auto"`` takes the compiled twin when
    this problem and these settings allow it.

    Raises:
        NativeUnavailable: ``backend="compiled"`` where it cannot run (the message says why).
    """
    unavailable = (compiled_feedback_unavailable if settings.rollout == "feedback" else compiled_open_unavailable)
    wanted = getattr(settings, "backend", "auto")
    if wanted == "python":
        return "python"
    reason = unavailable(problem, settings)
    if reason is None:
        return "compiled"
    if wanted == "compiled":
        raise NativeUnavailable(f"NVC backend='compiled' cannot run: {reason}")
    return "python"


class KernelResult(NamedTuple):
    """One compiled update: the plan ``V`` (N, nu), the accepted closed-loop states ``X`` (N+1, nx)
    and applied controls ``U`` (N, nu) (undefined when ``status`` is ``NONFINITE``), and the
    kernel's record (status, costs, iterations, ..., the step memory after it)."""

    V: np.ndarray
    X: np.ndarray
    U: np.ndarray
    status: UpdateStatus
    record: object


class CompiledFeedbackUpdate:
    """The whole update of one control step in one call, its settings bound once.

    Args:
        problem: the problem (its discretization must have the compiled sweeps and the generated
            step; its cost a compiled form: :func:`compiled_feedback_unavailable` is ``None``).
        settings: NVC's settings; R_inv: the inverse of the checked metric ``R`` (nu, nu).
        u_min, u_max: the controller's limits (nu,).
    """

    def __init__(self, problem: ControlProblem, settings: NVCSettings, R_inv: np.ndarray, u_min: np.ndarray,
                 u_max: np.ndarray):
        disc = problem.discretization
        self.problem = problem
        self._kernel = disc.native.feedback_nvc_update
        self._model, self._step, self._vjp = problem.robot.model, disc.generated.step, disc.generated.vjp
        _, R_u = problem.cost_model.native_cost_args()
        s = settings
        self._settings = disc.native.FeedbackNvcSettings({
            "B": np.ascontiguousarray(disc.B, dtype=float), "lo": np.asarray(u_min, float),
            "hi": np.asarray(u_max, float), "dt": float(problem.dt), "R_inv": np.ascontiguousarray(R_inv, float),
            "gamma": float(s.gamma), "k": float(s.k), "max_backtracks": int(s.max_backtracks),
            "dJ_min": float(s.dJ_min), "iterations": int(s.iterations), "converged_tol": float(s.converged_tol),
            "R_u": np.ascontiguousarray(R_u, dtype=float), "until_fit": s.iterate == "until_fit",
            "fit_ratio": float(s.fit_ratio), "step_memory": bool(s.step_memory), "grow_ratio": float(s.grow_ratio),
            "interpolate": s.first_step == "interpolate",
        })

    def __call__(self, x0: np.ndarray, V: np.ndarray, K: np.ndarray, Xbar: np.ndarray, beta_prev: int,
                 last_ratio: float) -> KernelResult:
        """The update from the measured state ``x0`` (nx,) and the plan ``V`` (N, nu) on the rollout
        with gains ``K`` (N, nu, 2nv) around the nominal ``Xbar`` (N+1, nx), with NVC's step memory."""
        N, nu = V.shape
        state_args, _ = self.problem.cost_model.native_cost_args()
        Vout, X, U = np.empty((N, nu)), np.empty((N + 1, Xbar.shape[1])), np.empty((N, nu))
        c = np.ascontiguousarray
        record = self._kernel(self._model, self._step, self._vjp, c(x0, dtype=float), c(V, dtype=float),
                              c(K).reshape(N * nu, -1), c(Xbar), self._settings, state_args, int(beta_prev),
                              float(last_ratio), Vout, X, U)
        return KernelResult(Vout, X, U, KERNEL_STATUS[record.status], record)
