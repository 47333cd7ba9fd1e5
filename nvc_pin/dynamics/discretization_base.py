"""The contract of every discretization ``x[k+1] = F(x[k], u[k])``: :class:`Discretization`.

A discretization steps the robot by ``dt`` [s] under a control held constant over the step,
and gives the step's exact tangent-space Jacobians ``F_x`` (2nv x 2nv) and ``F_u`` (2nv x nu)
on the ordering ``(dq, dv)``. Besides the values, it declares what it can do faster, so that
:class:`~nvc_pin.ocp.problem.ControlProblem` and the controllers choose their path once by
reading plain attributes:

* :attr:`~Discretization.native`: the compiled Euler sweeps' module, whose costate passes
  (eq. (6) backwards, ``F_u^T rho``) a problem may use with this discretization's Jacobians;
* :attr:`~Discretization.generated`: the model's generated step (its vector-Jacobian product
  gives NVC's costates without ``F_x``);
* :attr:`~Discretization.shift_memo`: whether the derivative sweep reuses the receding-horizon
  shift of a previous sweep (then evaluating a line-search candidate by a sweep pays off);
* the ``feedback_*`` methods: compiled passes of a pre-stabilised rollout, ``None`` when absent.

The implementations: :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`,
:class:`~nvc_pin.dynamics.rk4.RK4` and
:class:`~nvc_pin.dynamics.hybrid.discretization.HybridDiscretization`.
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from ..validation import positive_float
from .buffers import SweepBuffers
from .continuous import Dynamics


class Discretization:
    """Common interface of the integration schemes, with the declared capabilities.

    A scheme provides :meth:`step` and :meth:`step_jacobians`; the horizon sweeps
    :meth:`rollout` and :meth:`rollout_jacobians` default to a loop over them.

    Attributes:
        robot: the robot.
        dt: step [s].
        dynamics: the continuous dynamics (ABA and its derivatives).
        model, data: the Pinocchio model and the data the steps use.
        B: the actuation matrix (nv, nu).
        name: the scheme's name (``"euler"``, ``"rk4"``, ``"hybrid-euler"``, ...).
        shift_memo: whether :meth:`rollout_jacobians` reuses the receding-horizon shift of a
            previous sweep (``False`` here).
    """

    name = "base"
    shift_memo = False

    def __init__(self, robot: Robot, dt: float):
        self.robot = robot
        self.dt = positive_float(dt, "dt")
        self.dynamics = Dynamics(robot)
        self.model = robot.model
        self.data = self.dynamics.data
        self.B = self.dynamics.B
        self._buffers: dict[int, SweepBuffers] = {}
        self._native = None
        self._generated = None

    # ----------------------------------------------------------- capabilities
    @property
    def native(self):
        """The compiled Euler sweeps' module (:mod:`nvc_pin.backends.native`, ``euler_sweeps``) whose
        costate passes go with this discretization's Jacobians, or ``None`` (Python passes)."""
        return self._native

    @property
    def uses_native(self) -> bool:
        """Whether compiled loops (:mod:`nvc_pin.backends.native`) are in use."""
        return self._native is not None

    @property
    def generated(self):
        """The model's generated step (:class:`~nvc_pin.backends.generated.GeneratedStep`: addresses of
        its compiled step, Jacobian and vector-Jacobian product), or ``None``."""
        return self._generated

    @property
    def uses_generated(self) -> bool:
        """Whether the model's generated step (:mod:`nvc_pin.backends.generated`) is in use: then the
        steps, rollouts and sweeps call it, and NVC's adjoint uses its vector-Jacobian product."""
        return self._generated is not None

    @property
    def open_update(self):
        """The compiled object whose ``nvc_update`` runs NVC's whole update on this discretization's
        open rollout in one call (:class:`~nvc_pin.control.compiled_update.CompiledOpenUpdate`), or
        ``None`` (none here)."""
        return None

    def buffers(self, N: int) -> SweepBuffers:
        """The preallocated buffers of a horizon of ``N`` steps (made once)."""
        buf = self._buffers.get(N)
        if buf is None:
            buf = self._buffers[N] = SweepBuffers(self.robot, N)
        return buf

    # ------------------------------------------------------- one step (schemes)
    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """One step from ``x`` (nq+nv,) under ``u`` (nu,): ``x'`` (nq+nv,)."""
        raise NotImplementedError

    def step_at(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Step ``k`` of a horizon (a time-varying scheme, e.g. a contact schedule, overrides it);
        here every step is :meth:`step`."""
        return self.step(x, u)

    def step_jacobians(self, x: np.ndarray, u: np.ndarray):  # pragma: no cover - interface
        """``(x', F_x, F_u)`` of one step: (nq+nv,), (2nv, 2nv), (2nv, nu)."""
        raise NotImplementedError

    # ------------------------------------------------------------ horizon sweeps
    def rollout(self, x0: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """States ``X`` (N+1, nq+nv) from ``x0`` under controls ``U`` (N, nu).

        Without ``out`` the result is an internal buffer, overwritten by the next call.
        """
        N = U.shape[0]
        X = self.buffers(N).X if out is None else out
        X[0] = x0
        for k in range(N):
            X[k + 1] = self.step(X[k], U[k])
        return X

    def rollout_jacobians(self, x0: np.ndarray, U: np.ndarray):
        """``(X, Fx, Fu)``: states and per-step Jacobians (internal buffers)."""
        N = U.shape[0]
        buf = self.buffers(N)
        buf.X_jac[0] = x0
        for k in range(N):
            xn, buf.Fx[k], buf.Fu[k] = self.step_jacobians(buf.X_jac[k], U[k])
            buf.X_jac[k + 1] = xn
        return buf.X_jac, buf.Fx, buf.Fu

    # ------------------------------------------------- compiled pre-stabilised passes
    @property
    def feedback_on_manifold(self) -> bool:
        """Whether :meth:`feedback_rollout` runs on a configuration space that is not flat (a
        free-flyer base); ``False`` here: the compiled pre-stabilised rollouts take flat tangents."""
        return False

    def feedback_rollout(self, x0, V, K, Xbar, lo, hi):
        """A compiled pre-stabilised rollout (see :meth:`SemiImplicitEuler.feedback_rollout
        <nvc_pin.dynamics.euler.SemiImplicitEuler.feedback_rollout>`); ``None`` here: a scheme
        without one is stepped in Python by the caller."""
        return None

    def feedback_costates(self, X, U, S, K, G, Gu):
        """Costates of a pre-stabilised rollout without ``F_x`` (see :meth:`SemiImplicitEuler.feedback_costates
        <nvc_pin.dynamics.euler.SemiImplicitEuler.feedback_costates>`); ``None`` here: use the step Jacobians."""
        return None

