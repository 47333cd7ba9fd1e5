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
    """Builds and solves the block-diagonal box QP of a horizon of ``N`` steps.

    ``p_k`` is often huge (1e6 and more with 1e4 cost weights), so the Hessian
    ``p p^T + R`` has a condition number ``~ |p|^2 / R`` that no QP solver survives. The
    QP is therefore lifted with one auxiliary ``s_k = p_k^T w_k`` per step:
    ``min sum 1/2 (s_k - alpha_k)^2 + 1/2 w_k^T R w_k`` subject to
    ``(p_k^T w_k - s_k) / |p_k| = 0`` and the box on ``w``: the same minimiser, with a
    Hessian ``diag(R, 1)`` and unit-norm constraint rows.
    """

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
        n_w = N * nu
        rows, cols = np.meshgrid(np.arange(nu), np.arange(nu), indexing="ij")
        off = (np.arange(N) * nu)[:, None, None]
        r = np.concatenate([(off + rows).ravel(), n_w + np.arange(N)])
        c = np.concatenate([(off + cols).ravel(), n_w + np.arange(N)])
        vals = np.concatenate([np.tile(R.ravel(), N), np.ones(N)])
        self._P = sp.csc_matrix((vals, (r, c)), shape=(n_w + N,) * 2)
        self._A_rows = np.concatenate([np.repeat(np.arange(N), nu), np.arange(N)])
        self._A_cols = np.concatenate([np.arange(n_w), n_w + np.arange(N)])

    def build(self, p: np.ndarray, alpha: np.ndarray, V: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        """The lifted QP as a :class:`qpsolvers.Problem` (inspectable, e.g. in tests)."""
        N, nu = self.N, self.nu
        norm = np.sqrt(np.einsum("ki,ki->k", p, p))
        norm = np.where(norm > 0, norm, 1.0)
        vals = np.concatenate([(p / norm[:, None]).ravel(), -1.0 / norm])
        A = sp.csc_matrix((vals, (self._A_rows, self._A_cols)), shape=(N, N * nu + N))
        q = np.concatenate([np.zeros(N * nu), -alpha])
        lb = np.concatenate([(lo - V).ravel(), np.full(N, -1e20)])
        ub = np.concatenate([(hi - V).ravel(), np.full(N, 1e20)])
        return self._qpsolvers.Problem(self._P, q, A=A, b=np.zeros(N), lb=lb, ub=ub)

    def solve(self, p, alpha, V, lo, hi) -> np.ndarray:
        """The update ``w`` (N, nu)."""
        problem = self.build(p, alpha, V, lo, hi)
        scale = max(1.0, float(np.abs(alpha).max()))
        sol = self._qpsolvers.solve_problem(problem, solver=self.solver, eps_abs=1e-10 * scale, eps_rel=0.0)
        # judged by its own residuals: qpsolvers' proxqp wrapper may report found=False on
        # sparse problems whose solution is fine
        if sol.x is None or not np.all(np.isfinite(sol.x)):
            raise SolverError(f"QP backend {self.solver!r} found no solution of the NVC box QP")
        eq = float(np.abs(problem.A @ sol.x).max())
        box = float(np.maximum(problem.lb - sol.x, sol.x - problem.ub).max())
        if eq > 1e-6 * scale or box > 1e-6 * scale:
            raise SolverError(
                f"QP backend {self.solver!r} returned an infeasible point (|Ax - b| = {eq:.3g}, box {box:.3g})"
            )
        w = sol.x[: self.N * self.nu].reshape(self.N, self.nu)
        return np.clip(w, lo - V, hi - V)
