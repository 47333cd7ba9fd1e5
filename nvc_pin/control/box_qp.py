"""The box-constrained NVC update as one sparse QP.

Per step ``k``: ``min_w 1/2 (p_k^T w - alpha_k)^2 + 1/2 w^T R w`` subject to
``u_min - v_k <= w <= u_max - v_k``. Its Hessian is ``p_k p_k^T + R`` and its linear term
``-alpha_k p_k``; without the box the minimiser is eq. (8). All ``N`` steps form one
block-diagonal QP. Since ``w = 0`` is feasible and ``alpha_k < 0``, the solution has
``p_k^T w <= 0``: a descent direction that is exact in the ``(Lambda + R)`` metric, unlike
clipping.

The steps are independent, so for a few inputs (``nu <= ENUMERATE_MAX_NU``) every step is
solved exactly by enumerating its active sets (each input free, at its lower or at its
upper bound: ``3^nu`` faces, all steps at once in numpy), in the well-conditioned
Sherman-Morrison form of eq. (8). Larger ``nu`` go to one sparse QP through
:mod:`qpsolvers` (lifted, see :class:`BoxQP`).
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from ..exceptions import SolverError

#: inputs up to which each step's box QP is solved by active-set enumeration (3^nu faces)
ENUMERATE_MAX_NU = 4


class FaceEnumeration:
    """Exact per-step solver of ``min 1/2 (p_k^T w - alpha_k)^2 + 1/2 w^T R w`` on a box.

    On a face with free inputs ``F`` and inputs ``A`` fixed at bounds ``w_A``, the minimiser
    is ``w_F = y (c + p_F^T t) / (1 + p_F^T y) - t`` with ``y = R_FF^-1 p_F``,
    ``t = R_FF^-1 R_FA w_A`` and ``c = alpha - p_A^T w_A`` (Sherman-Morrison, no
    cancellation when ``|p|`` is huge). The optimum is the feasible face minimiser of least
    objective: the global minimiser lies on some face and minimises the objective there.
    """

    def __init__(self, R: np.ndarray):
        self.R = np.asarray(R, float)
        nu = self.R.shape[0]
        self.faces = []
        for pattern in itertools.product((0, -1, 1), repeat=nu):  # 0 free, -1 lower, +1 upper
            pat = np.array(pattern)
            F, A = np.flatnonzero(pat == 0), np.flatnonzero(pat != 0)
            RinvFF = np.linalg.inv(self.R[np.ix_(F, F)]) if F.size else np.zeros((0, 0))
            T = RinvFF @ self.R[np.ix_(F, A)] if F.size and A.size else np.zeros((F.size, A.size))
            self.faces.append((pat, F, A, RinvFF, T))

    def objective(self, p: np.ndarray, alpha: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Per-step objective (N,)."""
        s = np.einsum("ki,ki->k", p, W) - alpha
        return 0.5 * s * s + 0.5 * np.einsum("ki,ij,kj->k", W, self.R, W)

    def solve(self, p: np.ndarray, alpha: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``w`` (N, nu) for bounds ``lo <= w <= hi`` (N, nu) with ``lo <= 0 <= hi``."""
        N, nu = p.shape
        best = np.zeros((N, nu))  # w = 0 is feasible
        f_best = self.objective(p, alpha, best)
        tol = 1e-12 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
        for pat, F, A, RinvFF, T in self.faces:
            W = np.empty((N, nu))
            wA = np.where(pat[A] < 0, lo[:, A], hi[:, A])
            W[:, A] = wA
            if F.size:
                pF = p[:, F]
                y = pF @ RinvFF.T
                t = wA @ T.T
                c = alpha - np.einsum("ki,ki->k", p[:, A], wA)
                W[:, F] = y * ((c + np.einsum("ki,ki->k", pF, t)) / (1.0 + np.einsum("ki,ki->k", pF, y)))[:, None] - t
            ok = np.all((W >= lo - tol) & (W <= hi + tol), axis=1)
            f = self.objective(p, alpha, W)
            better = ok & (f < f_best)
            best[better] = W[better]
            f_best[better] = f[better]
        return np.clip(best, lo, hi)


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
        self.N, self.nu, self.R, self.solver = N, nu, R, solver
        self.enumeration = FaceEnumeration(R) if nu <= ENUMERATE_MAX_NU else None
        try:
            import qpsolvers
        except ImportError:  # pragma: no cover - qpsolvers is a dependency
            raise SolverError("saturation='qp' needs qpsolvers: pip install qpsolvers proxsuite") from None
        if solver not in qpsolvers.available_solvers:
            raise SolverError(
                f"QP backend {solver!r} is not installed; available: {qpsolvers.available_solvers} "
                "(pip install proxsuite gives 'proxqp')"
            )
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

    def solve(self, p, alpha, V, lo, hi, method: str | None = None) -> np.ndarray:
        """The update ``w`` (N, nu); ``method`` ``"enumerate"`` or ``"qp"`` (default: enumerate
        when ``nu <= ENUMERATE_MAX_NU``)."""
        if method is None:
            method = "enumerate" if self.enumeration is not None else "qp"
        if method == "enumerate":
            enum = self.enumeration or FaceEnumeration(self.R)
            return enum.solve(np.asarray(p, float), np.asarray(alpha, float), lo - V, hi - V)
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
