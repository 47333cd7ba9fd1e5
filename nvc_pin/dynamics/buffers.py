"""Preallocated arrays of the horizon sweeps: :class:`SweepBuffers`.

One set per horizon length ``N``, made once by
:meth:`Discretization.buffers <nvc_pin.dynamics.discretization_base.Discretization.buffers>` and
overwritten by every sweep (the hot loops never allocate them again).
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot


class SweepBuffers:
    """Preallocated arrays of a horizon of ``N`` steps.

    Attributes:
        N: the number of steps.
        X: states (N+1, nq+nv) of plain rollouts (line-search candidates).
        X_jac: states (N+1, nq+nv) of the derivative sweep; U_jac: its controls (N, nu), the
            shift memo's key (NaN: nothing remembered).
        tau: generalized forces ``B u`` (N, nv) [N or N m].
        dadq, dadv, Minv: ABA derivatives ``da/dq``, ``da/dv`` and ``M^-1`` per step (N, nv, nv).
        Jq, Jv: ``pin.dIntegrate`` Jacobians per step (N, nv, nv), ``None`` on flat models
            (where they are the identity).
        Fx, Fu: step Jacobians (N, 2nv, 2nv) and (N, 2nv, nu) on the tangent ordering ``(dq, dv)``.
    """

    def __init__(self, robot: Robot, N: int):
        nq, nv, nu = robot.nq, robot.nv, robot.nu
        self.N = N
        self.X = np.zeros((N + 1, nq + nv))
        self.X_jac = np.zeros((N + 1, nq + nv))
        self.U_jac = np.full((N, nu), np.nan)
        self.tau = np.zeros((N, nv))
        self.dadq = np.zeros((N, nv, nv))
        self.dadv = np.zeros((N, nv, nv))
        self.Minv = np.zeros((N, nv, nv))
        self.Jq = None if robot.is_flat else np.zeros((N, nv, nv))
        self.Jv = None if robot.is_flat else np.zeros((N, nv, nv))
        self.Fx = np.zeros((N, 2 * nv, 2 * nv))
        self.Fu = np.zeros((N, 2 * nv, nu))
