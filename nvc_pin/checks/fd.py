"""Central finite differences on the manifold, and the error floor that sets their tolerance.

A quantity's analytic Jacobian ``A`` (m x n) is compared with the central difference of the
function it differentiates, ``y = f(z)``, along the tangent coordinates of ``z`` (a state is
perturbed by ``x (+) dz``: ``pin.integrate`` on ``q``, plus on ``v``; the output is read as
``f(z (+) dz) (-) f(z)``). Column ``j`` is perturbed by ``h_j = STEP * s_j`` with ``s_j`` the size
of that input [unit z_j] (:mod:`.samples`: ``max(1, |x_j|)`` for a state's coordinate, ``max(|u_j|,
(B^T M B)_jj)`` for a control: the torque that gives its joint 1 rad/s^2), at two step sizes:

.. math::
    D_{ij}(h) = \\frac{f_i(z \\oplus h_j e_j) - f_i(z \\oplus (-h_j e_j))}{2 h_j}
    \\qquad [\\text{unit } y_i / \\text{unit } z_j]

and ``D(2h)`` likewise. What ``D(h)`` can be trusted to, entry by entry [unit y_i / unit z_j]:

* **truncation**, ``D(h) - f' = c h^2 + O(h^4)``, so ``D(h) - D(2h) = -3 c h^2``: the Richardson
  estimate ``T_ij = |D_ij(h) - D_ij(2h)| / 3`` (it also carries the two steps' rounding noise);
* **rounding**, ``R_ij = (eps m_i + nu_i) / h_j``: ``eps m_i`` [unit y_i] is the rounding
  of ``f_i``'s value, ``m_i = |y_i| + sum_k |A_ik| s_k`` (the value itself and each input's own
  rounding carried through the Jacobian; ``eps`` = 2.2e-16, machine epsilon); ``nu_i`` [unit y_i]
  is the noise of ``f_i`` measured at the point: ``f`` evaluated at :data:`PROBE_POINTS` points
  ``z (+) t d`` along one random direction ``d`` with ``|t d_j| <= PROBE s_j``, minus a quadratic
  fit, the largest residual (an algorithm can round far worse than ``eps m``: Pinocchio's ABA
  in the WORLD convention, which semi-implicit Euler uses, is about 200 times noisier than in
  the LOCAL one on Talos; the located event time of an impact adds its own, :mod:`.hybrid`);
* **the analytic side's own rounding**, ``E_ij`` [unit y_i / unit z_j]: the analytic Jacobian is
  computed in floating point too, and where the model is ill conditioned its rounding is far
  above ``eps |A_ij|`` (iCub's neck, links with mass and no rotational inertia, cond ``M`` ~ 1e10:
  ABA's derivatives are off by 5e-14 of their largest entry, 2e-8 of the entry itself, and the
  RK4 step's and its gradient's by more). It is measured like ``nu``: the analytic Jacobian at
  points along the probe's direction (:data:`ANALYTIC_PROBE_POINTS` of them: each is a
  derivative evaluation), minus a quadratic fit, the largest residual (:func:`jacobian_noise`).

The tolerance of entry ``ij`` is ``tol_ij = SAFETY (T_ij + R_ij + E_ij)`` [unit y_i / unit z_j], and the
entry passes when ``|A_ij - D_ij(h)| <= tol_ij``. :data:`SAFETY` = 10 because each term is an
estimate within a small factor of the error it stands for: a difference whose error is all
truncation sits at ``err / tol = 1 / SAFETY = 0.1``, and over the 126 checks of the
example-robot-data robots, fixed and floating base (``python benchmarks/check_all_robots.py``),
the largest ``err / tol`` of a correct derivative is 0.23; a wrong entry by a relative ``1e-4``
exceeds its tolerance by orders of magnitude.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

#: machine epsilon of float64 (relative rounding of one operation)
EPS = float(np.finfo(float).eps)
#: the relative step of the central differences: ``h_j = STEP s_j``; near the optimum
#: ``(eps)^(1/3) ~ 6e-6`` of a central difference, where truncation and rounding are both ~1e-10
STEP = 1e-5
#: the safety factor on the estimated error floor (see the module)
SAFETY = 10.0
#: the points and the relative half-width of the noise probe (see the module): small enough that
#: a quadratic fits ``f`` there to far below its rounding, many enough for a fair largest residual
PROBE_POINTS = 16
PROBE = 1e-9
#: the points of the analytic Jacobian's probe (:func:`jacobian_noise`): fewer, since each is a
#: derivative evaluation (an RK4 step's Jacobian, an adjoint), but as far apart
ANALYTIC_PROBE_POINTS = 8


class CentralDifference(NamedTuple):
    """A central-difference Jacobian and its truncation estimate.

    Attributes:
        D: ``D(h)`` (m, n) [unit y_i / unit z_j].
        truncation: ``|D(h) - D(2h)| / 3`` (m, n), same units.
        h: the steps ``h_j`` (n,) [unit z_j].
        noise: ``nu_i`` (m,) [unit y_i], the measured noise of each output.
    """

    D: np.ndarray
    truncation: np.ndarray
    h: np.ndarray
    noise: np.ndarray


def central_difference(
    f: Callable[[np.ndarray], np.ndarray], sizes: np.ndarray, step: float = STEP, seed: int = 0
) -> CentralDifference:
    """Central differences of ``f`` at two step sizes and its measured noise (see the module).

    Args:
        f: ``dz`` (n,) -> ``f(z (+) dz) (-) f(z)`` (m,), the output's change for a tangent
            perturbation of the input (a scalar output may be returned as a float).
        sizes: ``s_j`` (n,): column ``j`` is perturbed by ``h_j = step s_j``.
        step: the relative step; seed: the probe's random direction.
    """
    sizes = np.asarray(sizes, dtype=float)
    n = sizes.size
    h = step * sizes
    cols1, cols2 = [], []
    dz = np.zeros(n)
    for j in range(n):
        values = []
        for scale in (1.0, -1.0, 2.0, -2.0):
            dz[j] = scale * h[j]
            values.append(np.atleast_1d(np.asarray(f(dz), dtype=float)))
        dz[j] = 0.0
        cols1.append((values[0] - values[1]) / (2.0 * h[j]))
        cols2.append((values[2] - values[3]) / (4.0 * h[j]))
    D1, D2 = np.array(cols1).T, np.array(cols2).T
    return CentralDifference(D1, np.abs(D1 - D2) / 3.0, h, probe_noise(f, sizes, seed))


def probe_noise(f: Callable[[np.ndarray], np.ndarray], sizes: np.ndarray, seed: int = 0) -> np.ndarray:
    """``nu_i`` (m,) [unit y_i]: the largest residual of a quadratic fit to ``f`` at
    :data:`PROBE_POINTS` points ``t d``, ``d`` a random direction scaled by ``sizes`` with
    ``|t d_j| <= PROBE sizes_j`` (see the module)."""
    d = np.random.default_rng(seed).uniform(-1.0, 1.0, sizes.size) * sizes * PROBE
    t = np.linspace(-1.0, 1.0, PROBE_POINTS)
    Y = np.array([np.atleast_1d(np.asarray(f(ti * d), dtype=float)) for ti in t])
    V = np.vander(t, 3)
    coef, *_ = np.linalg.lstsq(V, Y, rcond=None)
    return np.abs(Y - V @ coef).max(axis=0)


def rounding_magnitude(values: np.ndarray, jacobian: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """``m_i = |y_i| + sum_k |A_ik| s_k`` (m,) [unit y_i]: what ``f_i``'s rounding is relative to.

    Args:
        values: ``|y_i|`` (m,), the size of each output's value (not of its change).
        jacobian: the analytic Jacobian (m, n) over every input the function reads.
        sizes: ``s_k`` (n,), the size of each input.
    """
    return np.abs(values) + np.abs(jacobian) @ np.asarray(sizes, dtype=float)


def tolerance(
    fd: CentralDifference, magnitude: np.ndarray, safety: float = SAFETY, analytic: np.ndarray | float = 0.0
) -> np.ndarray:
    """``tol_ij = safety (T_ij + (eps m_i + nu_i) / h_j + E_ij)`` (m, n) [unit y_i / unit z_j] (see the module).

    Args:
        fd: the central difference (its truncation ``T`` and measured noise ``nu``);
        magnitude: ``m_i`` (m,) [unit y_i] (:func:`rounding_magnitude`); safety: the factor on the floor.
        analytic: ``E`` (m, n) or a scalar, the analytic side's rounding (:func:`jacobian_noise`).
    """
    floor = EPS * np.asarray(magnitude, dtype=float) + fd.noise
    return safety * (fd.truncation + np.atleast_1d(floor)[:, None] / fd.h[None, :] + analytic)


def jacobian_noise(
    jacobian: Callable[[np.ndarray], np.ndarray], sizes: np.ndarray, seed: int = 0, points: int = ANALYTIC_PROBE_POINTS
) -> np.ndarray:
    """``E_ij`` (m, n): the largest residual of a quadratic fit to the analytic ``jacobian(dz)`` (the
    Jacobian at ``z (+) dz``) at ``points`` points ``t d`` along the probe's direction of
    :func:`probe_noise` (see the module)."""
    sizes = np.asarray(sizes, dtype=float)
    d = np.random.default_rng(seed).uniform(-1.0, 1.0, sizes.size) * sizes * PROBE
    t = np.linspace(-1.0, 1.0, points)
    Y = np.array([np.asarray(jacobian(ti * d), dtype=float) for ti in t])
    V = np.vander(t, 3)
    flat = Y.reshape(len(t), -1)
    coef, *_ = np.linalg.lstsq(V, flat, rcond=None)
    return np.abs(flat - V @ coef).max(axis=0).reshape(Y.shape[1:])
