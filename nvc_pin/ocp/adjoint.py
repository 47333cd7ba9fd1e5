"""The discrete adjoint's pieces: its result :class:`AdjointSolution` and :class:`CostateRecursion`.

The costates of eq. (6) on the grid, ``rho_N = g_N``, ``rho_k = F_x[k]^T rho_{k+1} + g_k``, with
``g`` the cost's state gradients (:meth:`~nvc_pin.ocp.cost_base.Cost.total_and_gradients`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded


@dataclass
class AdjointSolution:
    """Everything one derivative sweep gives.

    Attributes:
        J: cost of the default control.
        X: states (N+1, nx).
        rho: costates on the tangent space (N+1, 2nv), ``rho[k] = dJ/dx_k``.
        gradient: ``dJ/dU`` (N, nu).
        p: ``h^T rho`` of the paper, ``F_u[k]^T rho[k+1] / dt`` (N, nu) [cost/(s unit u)].
    """

    J: float
    X: np.ndarray
    rho: np.ndarray
    gradient: np.ndarray
    p: np.ndarray


class CostateRecursion:
    """Solves ``rho_N = g_N``, ``rho_k = F_x[k]^T rho_{k+1} + g_k`` for all ``k``.

    For small tangent dimensions the recursion is one upper-triangular banded linear
    system (unit diagonal, ``-F_x[k]^T`` on the block above it) solved by LAPACK in one
    call, which beats a Python loop over ``N`` matrix-vector products; larger models use
    the loop.
    """

    BANDED_MAX_NDX = 12

    def __init__(self, N: int, ndx: int, native=None):
        self.N, self.n = N, ndx
        self.native = native  # the compiled recursion (nvc_pin.backends.native), when available
        self.banded = native is None and ndx <= self.BANDED_MAX_NDX
        #: the costates' buffer (N+1, ndx): every solve writes it (compiled passes too)
        self.rho = np.zeros((N + 1, ndx))
        if self.banded:
            n = ndx
            self.upper = 2 * n - 1
            K, Ir, Jc = np.meshgrid(np.arange(N), np.arange(n), np.arange(n), indexing="ij")
            rows = K * n + Ir
            self._cols = (K + 1) * n + Jc
            self._band = self.upper + rows - self._cols
            self._ab = np.zeros((self.upper + 1, (N + 1) * n))
            self._ab[self.upper] = 1.0

    def solve(self, Fx: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Costates (N+1, ndx), an internal buffer."""
        if self.native is not None:
            self.native.costates(Fx.reshape(self.N * self.n, self.n), np.ascontiguousarray(G), self.rho)
            return self.rho
        if self.banded:
            self._ab[self._band, self._cols] = -Fx.transpose(0, 2, 1)
            sol = solve_banded((0, self.upper), self._ab, G.reshape(-1), check_finite=False)
            self.rho[:] = sol.reshape(self.N + 1, self.n)
            return self.rho
        rho = self.rho
        rho[-1] = G[-1]
        for k in range(self.N - 1, -1, -1):
            rho[k] = Fx[k].T @ rho[k + 1] + G[k]
        return rho
