"""A frame's pose against targets on SE(3), and the cost of an arm's tool task: :class:`FramePoseCost`.

The frame term, per state ``x_k`` (``q_k`` its configuration) and target ``T_k``:

.. math::
    e_k = \\log_6(T_k^{-1} M(q_k)) \\in \\mathbb{R}^6,\\qquad
    c = dt \\sum_{k<N} \\tfrac12 e_k^T W e_k + \\tfrac12 e_N^T W_N e_N,

``M(q)`` the frame's placement, ``e`` its twist from the target in the frame's own axes (linear part
first [m], then angular [rad]), ``W = diag(w)``, ``W_N = diag(w_N)``. With ``J_k`` the frame's
``LOCAL`` Jacobian and ``L_k = Jlog6(T_k^{-1} M(q_k))``:

* exact gradient: ``dc/dq_k = dt J_k^T L_k^T W e_k`` (``W_N`` at ``N``);
* Gauss-Newton model: ``d^2c/dq_k^2 ~ dt (L_k J_k)^T W (L_k J_k)``, positive semi-definite, the
  quadratic model the feedback rollout's gains and iLQR take (:meth:`FramePoseCost.gain_weights`).

:class:`FramePoseCost` adds the term to :class:`~nvc_pin.ocp.cost.QuadraticCost`'s, each a named
term with its weight (:meth:`FramePoseCost.term_totals`): ``"frame"``; ``"posture"``, the state
error from ``x_goal`` weighted ``Q`` (``P`` at the end); ``"control"``, ``R_u`` on ``u - u_ref``;
``"limits"``, the soft wall. The targets are one per state, so they can follow a path over the
horizon (:meth:`FramePoseCost.set_targets`). With the compiled loops the whole cost is one compiled
pass (``euler_sweeps.trajectory_cost``, the ``FrameCost`` of ``trajectory_cost.hpp``), which NVC's
compiled update charges too; ``backend="python"`` keeps the Pinocchio loop below (equal to rounding).
Flat (fixed-base) robots only.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import FrameNotFound, InvalidParameter, NonFiniteError, ShapeError
from ..model.robot import Robot
from .cost import QuadraticCost
from .limit_wall import LimitWall

#: the names of :class:`FramePoseCost`'s terms, in the order :meth:`~FramePoseCost.term_totals` gives them
TERM_NAMES = ("frame", "posture", "control", "limits")


def frame_id(robot: Robot, frame: str | int) -> int:
    """The index of ``frame`` (a name or an index) in the robot's model; of a name that several frames
    carry, the last one's.

    Raises:
        FrameNotFound: an unknown name or index (the message lists the model's frames).
    """
    model = robot.model
    names = [f.name for f in model.frames]
    if isinstance(frame, (int, np.integer)) and not isinstance(frame, bool):
        if 0 <= int(frame) < model.nframes:
            return int(frame)
    elif isinstance(frame, str):
        found = [i for i, name in enumerate(names) if name == frame]
        if found:  # a name twice (a body and its joint's frame): the last, the body's
            return found[-1]
    raise FrameNotFound(frame, names)


def pose_array(poses, count: int | None = None, what: str = "targets") -> np.ndarray:
    """``(K, 12)`` rows ``(R row-major, p)`` of ``poses``: one ``pin.SE3``, a list of them, or an array
    of homogeneous matrices (4, 4) or (K, 4, 4); one pose is repeated ``count`` times.

    Raises:
        ShapeError: another shape, or a number of poses other than ``count``.
        NonFiniteError: a pose with NaN or infinity.
    """
    if isinstance(poses, pin.SE3):
        H = poses.homogeneous[None]
    elif isinstance(poses, (list, tuple)) and poses and all(isinstance(p, pin.SE3) for p in poses):
        H = np.stack([p.homogeneous for p in poses])
    else:
        H = np.asarray(poses, dtype=float)
        if H.ndim == 2:
            H = H[None]
    if H.ndim != 3 or H.shape[1:] != (4, 4):
        raise ShapeError(what, np.shape(H), "a pin.SE3, a list of them, or homogeneous matrices (4, 4) or (K, 4, 4)")
    if not np.all(np.isfinite(H)):
        raise NonFiniteError(what)
    if count is not None:
        if H.shape[0] == 1:
            H = np.repeat(H, count, axis=0)
        elif H.shape[0] != count:
            raise ShapeError(what, H.shape, f"one pose or {count} (one per state)")
    out = np.empty((H.shape[0], 12))
    out[:, :9] = H[:, :3, :3].reshape(-1, 9)
    out[:, 9:] = H[:, :3, 3]
    return out


def _se3(row: np.ndarray) -> pin.SE3:
    """The ``pin.SE3`` of a row ``(R row-major, p)`` (12,)."""
    return pin.SE3(row[:9].reshape(3, 3).copy(), row[9:].copy())


def _weights6(w, what: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(w, dtype=float), (6,)) if np.ndim(w) <= 1 and np.size(w) in (1, 6) else None
    if arr is None or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidParameter(what, np.asarray(w).tolist(), "a number >= 0 or 6 numbers >= 0 (3 on the position "
                                                             "[1/(m^2 s)], then 3 on the orientation [1/(rad^2 s)])")
    return arr.copy()


class FramePoseTerm:
    """The frame term of the module: ``frame``, the weights and one target per state.

    Args:
        robot: a flat (fixed-base) robot.
        frame: the frame's name or index.
        weight: ``w``, a number or 6 [1/(m^2 s)] x3 then [1/(rad^2 s)] x3, on the running states.
        terminal_weight: ``w_N`` (same units times s), on the last state.

    Attributes:
        frame_id: the frame's index; targets: ``(K, 12)`` (rotation row-major, translation), set by
            :meth:`set_targets`.

    Raises:
        FrameNotFound: an unknown frame; InvalidParameter: a bad weight or a robot that is not flat.
    """

    def __init__(self, robot: Robot, frame: str | int, weight, terminal_weight):
        if not robot.is_flat:
            raise InvalidParameter("robot", robot.name, "a robot with only revolute, prismatic and continuous joints "
                                                        "(a fixed-base arm) for a frame pose cost")
        self.robot = robot
        self.frame_id = frame_id(robot, frame)
        self.frame = robot.model.frames[self.frame_id].name
        self.weight = _weights6(weight, "frame weight")
        self.terminal_weight = _weights6(terminal_weight, "frame terminal_weight")
        self.targets = np.zeros((0, 12))
        self._data = robot.model.createData()

    def set_targets(self, poses, count: int) -> None:
        """One target per state (``count`` of them), or one for all (:func:`pose_array`)."""
        self.targets = np.ascontiguousarray(pose_array(poses, count))

    def target(self, k: int) -> pin.SE3:
        """Target ``k`` as a ``pin.SE3``."""
        return _se3(self.targets[k])

    def native_args(self) -> tuple:
        """``(frame_id, targets (K, 12), w, w_N)``, the compiled ``FrameCost``'s form."""
        return self.frame_id, self.targets, self.weight, self.terminal_weight

    def _check(self, X: np.ndarray) -> None:
        if self.targets.shape[0] != X.shape[0]:
            raise ShapeError("frame targets", self.targets.shape, f"({X.shape[0]}, 12): one per state "
                                                                   "(set_targets(poses, N + 1))")

    def placement(self, q: np.ndarray) -> pin.SE3:
        """The frame's placement at ``q`` (a copy)."""
        model, data = self.robot.model, self._data
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, self.frame_id).copy()

    def errors(self, X: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        """``e_k = log6(T_k^-1 M(q_k))`` (K, 6), linear part first [m, rad]; ``targets`` (K, 12)
        instead of the term's own."""
        if targets is None:
            self._check(X)
            targets = self.targets
        nq = self.robot.nq
        return np.array([pin.log6(_se3(targets[k]).actInv(self.placement(X[k, :nq]))).vector for k in range(len(X))])

    def _local(self, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(e_k, L_k J_k)`` at state ``k``: the error (6,) and its Jacobian in ``q`` (6, nv)."""
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        M = pin.updateFramePlacement(model, data, self.frame_id)
        E = self.target(k).actInv(M)
        J = pin.getFrameJacobian(model, data, self.frame_id, pin.LOCAL)
        return pin.log6(E).vector, pin.Jlog6(E) @ J

    def add_to(self, X: np.ndarray, dt: float, Gx: np.ndarray | None = None) -> float:
        """The term's part of ``J`` for the states ``X`` (N+1, nx); its gradient added to ``Gx``
        (N+1, 2nv) when given."""
        self._check(X)
        nq, nv, N = self.robot.nq, self.robot.nv, X.shape[0] - 1
        run = last = 0.0
        for k in range(N + 1):
            w = self.weight if k < N else self.terminal_weight
            if Gx is None:
                e = pin.log6(self.target(k).actInv(self.placement(X[k, :nq]))).vector
            else:
                e, LJ = self._local(k, X[k, :nq])
                Gx[k, :nv] += (dt if k < N else 1.0) * (LJ.T @ (w * e))
            c = 0.5 * float(e @ (w * e))
            if k < N:
                run += c
            else:
                last = c
        return dt * run + last

    def running_hessian(self, q: np.ndarray, target: pin.SE3) -> np.ndarray:
        """The Gauss-Newton block ``(L J)^T W (L J)`` (nv, nv) at ``q`` against ``target``, per second
        (the running weight without ``dt``)."""
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        E = target.actInv(pin.updateFramePlacement(model, data, self.frame_id))
        LJ = pin.Jlog6(E) @ pin.getFrameJacobian(model, data, self.frame_id, pin.LOCAL)
        return LJ.T @ (self.weight[:, None] * LJ)

    def gauss_newton(self, X: np.ndarray, dt: float) -> np.ndarray:
        """``dt (L_k J_k)^T W (L_k J_k)`` at the running states and ``W_N`` at the last, (N+1, nv, nv)."""
        self._check(X)
        nq, N = self.robot.nq, X.shape[0] - 1
        H = np.empty((N + 1, self.robot.nv, self.robot.nv))
        for k in range(N + 1):
            _, LJ = self._local(k, X[k, :nq])
            w = dt * self.weight if k < N else self.terminal_weight
            H[k] = LJ.T @ (w[:, None] * LJ)
        return H


class FramePoseCost(QuadraticCost):
    """:class:`~nvc_pin.ocp.cost.QuadraticCost` plus a frame's pose against targets (see the module).

    Args:
        robot: a flat (fixed-base) robot.
        frame: the frame's name or index (the tool).
        targets: the target pose(s): one ``pin.SE3`` (or (4, 4) matrix) for every state, or one per
            state (then ``N + 1`` of them; :meth:`set_targets` changes them, e.g. before each update).
        frame_weight, frame_terminal_weight: ``w`` and ``w_N`` of the frame term (:class:`FramePoseTerm`).
        Q, x_goal, P, R_u, u_ref, wall, backend: the posture, control and limit terms, as
            :class:`~nvc_pin.ocp.cost.QuadraticCost` (``Q = 0`` is allowed: the frame term alone).

    Raises:
        FrameNotFound: an unknown frame; InvalidParameter, ShapeError, NonFiniteError: bad weights,
        targets or goal (and :class:`~nvc_pin.ocp.cost.QuadraticCost`'s).
    """

    def __init__(self, robot: Robot, frame: str | int, targets, Q: npt.ArrayLike = 0.0, *,
                 frame_weight=1.0, frame_terminal_weight=1.0, x_goal: npt.ArrayLike | None = None,
                 P: npt.ArrayLike | None = None, R_u: npt.ArrayLike | None = None, u_ref: npt.ArrayLike | None = None,
                 wall: LimitWall | None = None, backend: str = "auto"):
        self.frame_term = FramePoseTerm(robot, frame, frame_weight, frame_terminal_weight)
        super().__init__(robot, Q, x_goal=x_goal, P=P, R_u=R_u, u_ref=u_ref, wall=wall, backend=backend)
        self.frame_term.targets = np.ascontiguousarray(pose_array(targets))

    def set_targets(self, poses, count: int) -> None:
        """The frame's targets: one per state (``count = N + 1`` of them), or one for all."""
        self.frame_term.set_targets(poses, count)

    def _fit_targets(self, X: np.ndarray) -> None:
        """A single target serves every state: repeated to the trajectory's length."""
        t = self.frame_term.targets
        if t.shape[0] == 1 and X.shape[0] != 1:
            self.frame_term.targets = np.ascontiguousarray(np.repeat(t, X.shape[0], axis=0))

    # ------------------------------------------------------------------- J
    def _native_total(self, X: np.ndarray, U: np.ndarray, dt: float, G: np.ndarray | None) -> float:
        Gu = np.empty(U.shape) if G is not None else np.empty((0, U.shape[1]))
        J = self._native.trajectory_cost(self.robot.model, X, np.ascontiguousarray(U, dtype=float),
                                         self.native_cost_args(), dt, G is not None,
                                         G if G is not None else np.empty((0, self.robot.ndx)), Gu)
        self._last_Gu = Gu
        return float(J)

    def total(self, X: np.ndarray, U: np.ndarray, dt: float) -> float:
        """``J`` of a trajectory ``X`` (N+1, nx) under ``U`` (N, nu): every term."""
        self._fit_targets(X)
        if self._use_native(X):
            return self._native_total(X, U, dt, None)
        return super().total(X, U, dt) + self.frame_term.add_to(X, dt)

    def total_and_gradients(self, X: np.ndarray, U: np.ndarray, dt: float):
        """``(J, Gx, Gu)`` as :meth:`QuadraticCost.total_and_gradients`, the frame term's included."""
        self._fit_targets(X)
        if self._use_native(X):
            G = np.zeros((X.shape[0], self.robot.ndx))
            J = self._native_total(X, U, dt, G)
            return J, G, (self._last_Gu if self.R_u is not None else None)
        J, Gx, Gu = super().total_and_gradients(X, U, dt)
        Gx = np.array(Gx, dtype=float)
        return J + self.frame_term.add_to(X, dt, Gx), Gx, Gu

    def running(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """``l(x_k, u_k)`` of every row (K,): the rows are the first K states, each against its target,
        the frame term with the running weight."""
        self._fit_targets(X)
        t = self.frame_term
        if X.shape[0] > t.targets.shape[0]:
            raise ShapeError("X", X.shape, f"at most {t.targets.shape[0]} rows (one per target)")
        E = t.errors(X, t.targets[: X.shape[0]])
        return super().running(X, U) + 0.5 * np.einsum("ki,i,ki->k", E, t.weight, E)

    def term_totals(self, X: np.ndarray, U: np.ndarray, dt: float) -> dict[str, float]:
        """``{name: its part of J}`` for :data:`TERM_NAMES` (Python, a report, not a hot path)."""
        self._fit_targets(X)
        E = self.errors(X)
        WE = self._weighted(E[:-1])
        posture = 0.5 * dt * float(np.einsum("ki,ki->", E[:-1], WE)) + 0.5 * float(E[-1] @ self.P @ E[-1])
        control = 0.0
        if self.R_u is not None:
            D = self.controls(U)
            control = 0.5 * dt * float(np.einsum("ki,ij,kj->", D, self.R_u, D))
        return {"frame": self.frame_term.add_to(X, dt), "posture": posture, "control": control,
                "limits": self._wall_total(X, dt)}

    def frame_errors(self, X: np.ndarray) -> np.ndarray:
        """``log6(T_k^-1 M(q_k))`` (K, 6) of the states against their targets."""
        self._fit_targets(X)
        return self.frame_term.errors(X)

    # ----------------------------------------------------- compiled and models
    def checks_finite_states(self, X: np.ndarray) -> bool:
        return self._use_native(X)

    def native_state_cost_args(self) -> tuple | None:
        """``None``: the open rollout's compiled passes know no frame term."""
        return None

    def native_cost_args(self) -> tuple | None:
        """QuadraticCost's four entries and the frame term's :meth:`FramePoseTerm.native_args`."""
        base = super().native_cost_args()
        return None if base is None else (*base, self.frame_term.native_args())

    def gain_weights(self, X: np.ndarray, dt: float) -> np.ndarray:
        """The cost's quadratic model along ``X`` (N+1, nx) for gains (Riccati, iLQR): ``dt Q`` plus the
        frame term's Gauss-Newton block at the running states, ``P`` plus it at the last (N+1, 2nv, 2nv)."""
        self._fit_targets(X)
        W = np.broadcast_to(dt * self.Q, (X.shape[0],) + self.Q.shape).copy()
        W[-1] = self.P
        nv = self.robot.nv
        W[:, :nv, :nv] += self.frame_term.gauss_newton(X, dt)
        return W
