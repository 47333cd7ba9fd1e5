"""The box-constrained NVC update as one sparse QP (DESIGN.md).

Per step ``k``: ``min_w 1/2 (p_k^T w - alpha_k)^2 + 1/2 w^T R w`` subject to
``u_min - v_k <= w <= u_max - v_k``. Its Hessian is ``p_k p_k^T + R`` and its linear term
``-alpha_k p_k``; without the box the minimiser is eq. (8). All ``N`` steps form one
block-diagonal QP solved in one call through :mod:`qpsolvers`. Since ``w = 0`` is feasible
and ``alpha_k < 0``, the solution has ``p_k^T w <= 0``: a descent direction that is exact
in the ``(Lambda + R)`` metric, unlike clipping.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..exceptions import SolverError


class BoxQP:
    """Builds and solves the block-diagonal box QP of a horizon of ``N`` steps."""

    def __init__(self, N: int, nu: int, R: np.ndarray, solver: str = "proxqp"):
        try:
            import qpsolvers
        except ImportError:  # pragma: no cover - qpsolvers is a dependency
            raise SolverError("saturation='qp' needs qpsolvers: pip install qpsolvers proxsuite") from None
        if solver not in qpsolvers.available_solvers:
            raise SolverError(
                f"QP backend {solver!r} is not installed; available: {qpsolvers.available_solvers} "
                "(pip install proxsuite gives 'proxqp')"
            )
        self.N, self.nu, self.R, self.solver = N, nu, R, solver
        self._qpsolvers = qpsolvers
        rows, cols = np.meshgrid(np.arange(nu), np.arange(nu), indexing="ij")
        off = (np.arange(N) * nu)[:, None, None]
        self._rows = (off + rows).ravel()
        self._cols = (off + cols).ravel()

    def build(self, p: np.ndarray, alpha: np.ndarray, V: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        """The QP as a :class:`qpsolvers.Problem` (inspectable, e.g. in tests)."""
        H = np.einsum("ki,kj->kij", p, p) + self.R
        P = sp.csc_matrix((H.ravel(), (self._rows, self._cols)), shape=(self.N * self.nu,) * 2)
        q = (-alpha[:, None] * p).ravel()
        lb = (lo - V).ravel()
        ub = (hi - V).ravel()
        return self._qpsolvers.Problem(P, q, lb=lb, ub=ub)

    def solve(self, p, alpha, V, lo, hi) -> np.ndarray:
        """The update ``w`` (N, nu)."""
        problem = self.build(p, alpha, V, lo, hi)
        sol = self._qpsolvers.solve_problem(problem, solver=self.solver, eps_abs=1e-10, eps_rel=0.0)
        if not sol.is_optimal(1e-6) or sol.x is None or not np.all(np.isfinite(sol.x)):
            raise SolverError(f"QP backend {self.solver!r} found no solution of the NVC box QP")
        w = sol.x.reshape(self.N, self.nu)
        return np.clip(w, lo - V, hi - V)
