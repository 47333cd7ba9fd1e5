"""The legged discretization's horizon loops in C++: :class:`CompiledContactEuler`.

:class:`~nvc_pin.systems.legged.discretization.ScheduledContactEuler` steps a horizon one Python call
per step (``step_at``, ``step_jacobians_at``). Its compiled twin runs the same steps in one call of the
``legged_steps`` module (:mod:`nvc_pin.backends.native`, ``legged_steps.cpp``): the open and the
pre-stabilised (feedback) rollouts, and the step Jacobians with the contact forces' Jacobians. The
results agree with the Python twin to rounding (``tests/test_legged_compiled.py``); the Python twin
stays the reference, and the fallback where the module did not build.

The C++ works in the contact modes' own constraint models, constraint data and ``pin.Data``
(:meth:`ContactModes.workspaces <nvc_pin.systems.legged.contact.ContactModes.workspaces>`, by
reference: the anchors and Baumgarte gains written into them are those it steps with), and in a copy
of the schedule, sent again whenever the schedule changed. Each rollout keeps its
forces, and each Jacobian sweep its trajectory, so that the cost's force terms
(:meth:`trajectory_forces`, :meth:`trajectory_force_jacobians`) and the costates
(:meth:`rollout_jacobians`) reuse them instead of stepping again.

A Jacobian sweep at given states (not a chained rollout) runs its independent steps on
:attr:`~CompiledContactEuler.threads` threads (default 2), each in its own copies of the modes'
``pin.Data`` and constraint data (the constraint models stay shared); the results are those of one
thread bit for bit. :meth:`~CompiledContactEuler.differences` and
:meth:`~CompiledContactEuler.difference_jacobians` batch the free-flyer's ``pin.difference`` and
``pin.dDifference`` over many states.

:func:`make_contact_euler` picks the twin by ``backend`` (:mod:`nvc_pin.backends.choice`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...backends.choice import compiled_module
from ...model.manifold import StateManifold
from ...model.robot import Robot
from .contact import ContactModes
from .discretization import ScheduledContactEuler
from .gait import HorizonSchedule


class _Linearization(NamedTuple):
    """A Jacobian sweep's trajectory and results: ``X`` (N+1, nx), ``U`` (N, nu), ``Fx`` (N, 2nv, 2nv),
    ``Fu`` (N, 2nv, nu), forces ``F`` (N, 3 nfeet) [N] and their Jacobians ``Lx`` (N, 3 nfeet, 2nv),
    ``Lu`` (N, 3 nfeet, nu) (rows of a foot in the air are 0); ``rollout``: ``X`` is the rollout of ``U``."""

    X: np.ndarray
    U: np.ndarray
    Fx: np.ndarray
    Fu: np.ndarray
    F: np.ndarray
    Lx: np.ndarray
    Lu: np.ndarray
    rollout: bool


class CompiledManifold(StateManifold):
    """:class:`~nvc_pin.model.manifold.StateManifold` whose batches with one goal per row
    (:meth:`differences`, :meth:`configuration_difference_jacobians`, and so
    :meth:`difference_jacobians`) run in one call of the ``legged_steps`` module, bit for bit the
    Python loops over ``pin.difference`` and ``pin.dDifference``.

    Args:
        robot: the robot; steps: its :class:`CompiledContactEuler` (the module's instance).
    """

    def __init__(self, robot: Robot, steps: CompiledContactEuler):
        super().__init__(robot)
        self._steps = steps

    def differences(self, Xref: np.ndarray, X: np.ndarray) -> np.ndarray:
        return self._steps.differences(Xref, X)

    def configuration_difference_jacobians(self, Xbar: np.ndarray, X: np.ndarray) -> np.ndarray:
        return self._steps.difference_jacobians(Xbar, X)


def _mask(key) -> int:
    """A contact set (nfeet bools) as the C++ mode's bit mask (bit ``i``: foot ``i`` down)."""
    return sum(1 << i for i, d in enumerate(key) if d)


class CompiledContactEuler(ScheduledContactEuler):
    """:class:`ScheduledContactEuler` whose horizon loops run in the ``legged_steps`` module.

    Args:
        robot, dt, modes, schedule: as :class:`ScheduledContactEuler`.
        native: the loaded ``legged_steps`` module (:func:`nvc_pin.backends.native.load`).

    The single steps (``step_at``, ``step_jacobians_at``) stay the Python twin's.
    """

    def __init__(self, robot: Robot, dt: float, modes: ContactModes, schedule: HorizonSchedule, native):
        super().__init__(robot, dt, modes, schedule)
        self._steps = native.LeggedSteps(self.model, np.ascontiguousarray(self.B), float(dt), modes.nfeet,
                                         modes.settings)
        #: the modes the C++ holds (their keys); the anchors' revision of the kept results
        self._sent: set = set()
        self._revision = modes.revision
        self._down: np.ndarray | None = None
        self._touchdown: np.ndarray | None = None
        #: the last rollout's ``(X, U, F)`` (copies; F (N, nfeet, 3)) for the forces
        self._rolled: tuple | None = None
        self._lin: _Linearization | None = None
        self._sweeps: dict[int, _Linearization] = {}
        self.manifold = CompiledManifold(robot, self)

    @property
    def threads(self) -> int:
        """The threads of a Jacobian sweep at given states (1: the calling thread alone); set with an
        int >= 1 (``ValueError`` otherwise). The results do not depend on it, bit for bit."""
        return self._steps.threads

    @threads.setter
    def threads(self, n: int) -> None:
        self._steps.set_threads(int(n))

    @property
    def feedback_on_manifold(self) -> bool:
        """``True``: :meth:`feedback_rollout` takes the free-flyer's difference."""
        return True

    # ------------------------------------------------------------ state of the C++ copy
    def start(self, t0: float, x0: np.ndarray) -> None:
        super().start(t0, x0)
        self._rolled = self._lin = None
        self._sync()

    def _sync(self) -> None:
        """Send the schedule, and the modes the C++ does not hold yet, when the schedule changed; forget
        the kept rollout and sweep when the schedule or the anchors changed."""
        s, modes = self.schedule, self.modes
        if modes.revision != self._revision:
            self._rolled = self._lin = None
            self._revision = modes.revision
        if self._down is not None and np.array_equal(self._down, s.down) \
                and np.array_equal(self._touchdown, s.touchdown):
            return
        for key in set(s.keys):
            modes.mode(key)  # every mode of the horizon exists
        for key, ws in modes.workspaces():
            if key not in self._sent:
                self._steps.set_mode(_mask(key), ws.cmodels, ws.cdatas, ws.data)
                self._sent.add(key)
        self._steps.set_schedule([_mask(key) for key in s.keys], [bool(t) for t in s.touchdown])
        self._down, self._touchdown = s.down.copy(), s.touchdown.copy()
        self._rolled = self._lin = None

    def _forces_of(self, X: np.ndarray, U: np.ndarray, F: np.ndarray) -> None:
        self._rolled = (X[: U.shape[0]].copy(), U.copy(), F.reshape(U.shape[0], self.modes.nfeet, 3))

    # ------------------------------------------------------------ rollouts
    def rollout(self, x0: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """States (N+1, nx) under ``U`` (see :meth:`ScheduledContactEuler.rollout`), in one C++ call."""
        N = U.shape[0]
        X = self.buffers(N).X if out is None else out
        if not X.flags.c_contiguous:
            return super().rollout(x0, U, out)
        self._sync()
        X[0] = x0
        U = np.ascontiguousarray(U, dtype=float)
        F = np.empty((N, 3 * self.modes.nfeet))
        self._steps.rollout(U, X, F)
        self._forces_of(X, U, F)
        return X

    def feedback_rollout(self, x0, V, K, Xbar, lo, hi):
        """The pre-stabilised rollout of :class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`:
        ``U_k = clip(V_k + K_k (X_k (-) Xbar_k), lo, hi)``, ``X_{k+1}`` the scheduled step; ``(X, U, S)``
        (new arrays), ``S`` 1 where ``U`` was not clipped."""
        N, nu = V.shape
        c = np.ascontiguousarray
        X = np.empty((N + 1, self.model.nq + self.model.nv))
        U, S, F = np.empty((N, nu)), np.empty((N, nu)), np.empty((N, 3 * self.modes.nfeet))
        X[0] = x0
        self._sync()
        self._steps.feedback_rollout(c(V, dtype=float), c(K, dtype=float).reshape(N * nu, -1), c(Xbar, dtype=float),
                                     c(lo, dtype=float), c(hi, dtype=float), X, U, S, F)
        self._forces_of(X, U, F)
        return X, U, S

    # ------------------------------------------------------------ Jacobians
    def _sweep_buffers(self, N: int, nu: int) -> _Linearization:
        """The arrays of a sweep of ``N`` steps (made once per ``N``, overwritten by each sweep)."""
        buf = self._sweeps.get(N)
        if buf is None:
            n, nc, nx = 2 * self.model.nv, 3 * self.modes.nfeet, self.model.nq + self.model.nv
            e = np.empty
            buf = self._sweeps[N] = _Linearization(e((N + 1, nx)), e((N, nu)), e((N, n, n)), e((N, n, nu)),
                                                   e((N, nc)), e((N, nc, n)), e((N, nc, nu)), False)
        return buf

    def _sweep(self, X: np.ndarray, U: np.ndarray, chain: bool) -> _Linearization:
        """The step and force Jacobians along ``(X, U)``: from ``X[0]`` (``chain``) or at each given ``X[k]``."""
        N, nu = U.shape
        n, nc = 2 * self.model.nv, 3 * self.modes.nfeet
        self._sync()
        b = self._sweep_buffers(N, nu)
        if chain:
            b.X[0] = X
        else:
            b.X[:] = X
        b.U[:] = U
        same = self._steps.sweep(b.U, b.X, b.Fx.reshape(N * n, n), b.Fu.reshape(N * n, nu), b.F,
                                 b.Lx.reshape(N * nc, n), b.Lu.reshape(N * nc, nu), chain)
        self._lin = b._replace(rollout=bool(same))
        return self._lin

    def _linearized(self, X: np.ndarray, U: np.ndarray) -> _Linearization:
        """The sweep at the given trajectory ``(X, U)`` (the kept one when it matches)."""
        lin = self._lin
        if lin is not None and np.array_equal(lin.U, U) and np.array_equal(lin.X, X):
            return lin
        return self._sweep(X, U, chain=False)

    def rollout_jacobians(self, x0: np.ndarray, U: np.ndarray):
        """``(X, Fx, Fu)`` of the rollout from ``x0`` under ``U`` (kept arrays, overwritten by the next
        sweep): the last sweep's when it was along that rollout."""
        lin = self._lin
        if not (lin is not None and lin.rollout and np.array_equal(lin.X[0], x0) and np.array_equal(lin.U, U)):
            lin = self._sweep(np.asarray(x0, dtype=float), U, chain=True)
        return lin.X, lin.Fx, lin.Fu

    # ------------------------------------------------------------ manifold differences
    def differences(self, Xref: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Tangent errors ``X[k] (-) Xref[k]`` (K, 2nv), a new array: ``pin.difference(model, qref_k, q_k)``
        [m, rad] in the first nv columns, ``v_k - vref_k`` [m/s, rad/s] in the last nv, bit for bit as
        the Python calls.

        Args:
            Xref, X: states (K, nq+nv).

        Raises:
            ValueError: ``Xref`` and ``X`` not both (K, nq+nv).
        """
        Xref, X = np.ascontiguousarray(Xref, dtype=float), np.ascontiguousarray(X, dtype=float)
        E = np.empty((X.shape[0] if X.ndim else 0, 2 * self.model.nv))
        self._steps.differences(Xref, X, E)
        return E

    def difference_jacobians(self, Xbar: np.ndarray, X: np.ndarray) -> np.ndarray:
        """``d(q_k (-) qbar_k)/dq_k`` (K, nv, nv), a new array: ``pin.dDifference(model, qbar_k, q_k,
        pin.ARG1)`` of each row (dimensionless: tangent error per tangent step), bit for bit.

        Args:
            Xbar, X: states (K, nq+nv) (only their configurations are used).

        Raises:
            ValueError: ``Xbar`` and ``X`` not both (K, nq+nv).
        """
        Xbar, X = np.ascontiguousarray(Xbar, dtype=float), np.ascontiguousarray(X, dtype=float)
        nv = self.model.nv
        K = X.shape[0] if X.ndim else 0
        J = np.empty((K, nv, nv))
        self._steps.difference_jacobians(Xbar, X, J.reshape(K * nv, nv))
        return J

    # ------------------------------------------------------------ contact forces (for the cost)
    def forces_at(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The contact forces (nfeet, 3) [N] of step ``k`` (the last rollout's when it took that step)."""
        rolled = self._rolled
        if rolled is not None and k < rolled[1].shape[0] and np.array_equal(rolled[0][k], x) \
                and np.array_equal(rolled[1][k], u):
            return rolled[2][k]
        return super().forces_at(k, x, u)

    def trajectory_forces(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The forces (N, nfeet, 3) [N] of ``(X, U)``: the last rollout's when it was that trajectory."""
        rolled = self._rolled
        N = U.shape[0]
        if rolled is not None and np.array_equal(rolled[1], U) and np.array_equal(rolled[0], X[:N]):
            return rolled[2].copy()
        return super().trajectory_forces(X, U)

    def trajectory_force_jacobians(self, X: np.ndarray, U: np.ndarray, knots) -> list[tuple]:
        """:meth:`force_jacobians_at` of the steps ``knots`` of ``(X, U)``, from one compiled sweep along it
        (which :meth:`rollout_jacobians` then reuses)."""
        lin = self._linearized(X, U)
        out = []
        for k in knots:
            feet = [i for i, d in enumerate(self.schedule.keys[self._knot(k)]) if d]
            rows = np.array([3 * i + j for i in feet for j in range(3)], dtype=int)
            out.append((lin.F[k, rows], lin.Lx[k, rows], lin.Lu[k, rows], feet))
        return out


def make_contact_euler(robot: Robot, dt: float, modes: ContactModes, schedule: HorizonSchedule,
                       backend: str = "auto") -> ScheduledContactEuler:
    """The legged discretization for ``backend``: :class:`CompiledContactEuler` on the ``legged_steps``
    module (``"auto"`` when it loaded, ``"compiled"``), else the Python :class:`ScheduledContactEuler`.

    Raises:
        InvalidParameter: an unknown backend.
        NativeUnavailable: ``backend="compiled"`` without the module.
    """
    native = compiled_module(backend, "ScheduledContactEuler", "legged_steps")
    if native is None:
        return ScheduledContactEuler(robot, dt, modes, schedule)
    return CompiledContactEuler(robot, dt, modes, schedule, native)
