"""The per-step pieces of box-constrained iLQR's backward pass (:class:`~nvc_pin.control.baselines.ilqr.ILQR`).

* :func:`box_qp`: ``min 1/2 x^T H x + g^T x`` subject to ``lo <= x <= hi`` by projected Newton
  with a free / clamped set (Tassa et al. 2014).
* :func:`box_gains`: the feedforward and the free-set feedback gain of one step.
* :func:`single_input_backward`: the whole recursion for one input, in scalar algebra.
* :class:`BackwardPass`: the recursion's result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray | None = None,
           iterations: int = 30, tol: float = 1e-10):
    """``min 1/2 x^T H x + g^T x`` s.t. ``lo <= x <= hi`` by projected Newton (H positive definite).

    Returns:
        ``(x, free)``: the minimiser and the mask of components not clamped at a bound.
    """
    n = g.shape[0]
    if n == 1:
        x_free = -g / H[0, 0]
        return np.clip(x_free, lo, hi), (lo < x_free) & (x_free < hi)
    x = np.clip(np.zeros(n) if x0 is None else x0, lo, hi)
    free = np.ones(n, dtype=bool)
    f = 0.5 * x @ H @ x + g @ x
    for _ in range(iterations):
        grad = H @ x + g
        clamped = ((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0))
        free = ~clamped
        if not free.any():
            break
        step = np.zeros(n)
        step[free] = -np.linalg.solve(H[np.ix_(free, free)], grad[free])
        a, improved = 1.0, False
        for _ in range(20):
            xn = np.clip(x + a * step, lo, hi)
            fn = 0.5 * xn @ H @ xn + g @ xn
            if fn <= f + 1e-12 * abs(f):
                improved = True
                break
            a *= 0.5
        if not improved:
            break
        done = f - fn < tol * (1.0 + abs(f))
        x, f = xn, fn
        if done:
            break
    grad = H @ x + g
    free = ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))
    return x, free


@dataclass
class BackwardPass:
    """Result of :meth:`ILQR.backward_pass`.

    Attributes:
        k: feedforward (N, nu); K: feedback gains (N, nu, 2nv); Vx: value gradients (N+1, 2nv);
        Vxx: value Hessians (N+1, 2nv, 2nv); Qu: (N, nu); dV: expected change ``(sum k^T Q_u,
        1/2 sum k^T Q_uu k)``, ``J(a) - J ~ a dV[0] + a^2 dV[1]``.
    """

    k: np.ndarray
    K: np.ndarray
    Vx: np.ndarray
    Vxx: np.ndarray
    Qu: np.ndarray
    dV: tuple[float, float]


def box_gains(Hreg: np.ndarray, Qu: np.ndarray, Qux: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               warm: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
    """One step of the backward pass: the feedforward ``k`` (nu,) of the box QP
    ``min 1/2 k^T H k + Q_u^T k``, ``lo <= k <= hi``, and the gain ``K`` (nu, n) on its free
    controls (zero on the clamped ones); ``None`` when ``H = Q_uu + mu I`` is not positive definite."""
    nu, n = Qux.shape
    if nu == 1:
        h = Hreg[0, 0]
        if not h > 0.0:
            return None
        du_free = -Qu[0] / h
        du = min(max(du_free, lo[0]), hi[0])
        return np.array([du]), (-Qux / h if lo[0] < du_free < hi[0] else np.zeros((1, n)))
    try:
        np.linalg.cholesky(Hreg)
    except np.linalg.LinAlgError:
        return None
    kk, free = box_qp(Hreg, Qu, lo, hi, warm)
    Kk = np.zeros((nu, n))
    if free.any():
        Kk[free] = -np.linalg.solve(Hreg[np.ix_(free, free)], Qux[free])
    return kk, Kk


def single_input_backward(Fx, Fu, lx, lxx, lu, luu, lo_all, hi_all, mu, kff, K, Vx, Vxx, Qus) -> BackwardPass | None:
    """The backward pass of :meth:`~nvc_pin.control.baselines.ilqr.ILQR.backward_pass` for one input
    with scalar algebra (fewer numpy calls per step), into the preallocated ``kff, K, Vx, Vxx, Qus``
    (``Vx[N]``, ``Vxx[N]`` set); ``None`` when ``Q_uu + mu`` is not positive."""
    N = Fx.shape[0]
    outer = np.outer
    luu0 = float(luu[0, 0])
    lo, hi = lo_all[:, 0], hi_all[:, 0]
    b_all = Fu[:, :, 0]
    At = Fx.transpose(0, 2, 1)
    vx, vxx = Vx[N], Vxx[N]
    d1 = d2 = 0.0
    for k in range(N - 1, -1, -1):
        At_k, b = At[k], b_all[k]
        VA = vxx @ Fx[k]
        Qx = lx[k] + At_k @ vx
        Qxx = lxx[k] + At_k @ VA
        qux = b @ VA
        vb = vxx @ b
        quu = luu0 + float(b @ vb)
        qu = float(lu[k, 0] + b @ vx)
        Qus[k, 0] = qu
        h = quu + mu
        if not h > 0.0:
            return None
        du_free = -qu / h
        if lo[k] < du_free < hi[k]:
            du = du_free
            Kk = qux * (-1.0 / h)
            vx = Qx + Kk * (quu * du + qu) + qux * du
            vxx = Qxx + outer(Kk, quu * Kk + qux) + outer(qux, Kk)
            K[k, 0] = Kk
        else:
            du = lo[k] if du_free <= lo[k] else hi[k]
            vx = Qx + qux * du
            vxx = Qxx
        kff[k, 0] = du
        d1 += du * qu
        d2 += 0.5 * quu * du * du
        Vx[k], Vxx[k] = vx, vxx
    return BackwardPass(k=kff, K=K, Vx=Vx, Vxx=Vxx, Qu=Qus, dV=(d1, d2))
