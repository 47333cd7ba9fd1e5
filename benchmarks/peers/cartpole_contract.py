"""What the cart-pole peer and :mod:`nvc_pin.experiments.bench.cartpole` agree on, in ``pinocchio`` and ``numpy`` only.

Both interpreters import this module from this folder (``benchmarks/peers/``): nvc_pin's (``pin`` 4.1,
through ``cartpole_runner.py``) and the peer's (``pin`` 4.0.0 beside Crocoddyl, ``crocoddyl_cartpole.py``),
so it imports neither ``nvc_pin`` nor ``crocoddyl``.

* The problem (:class:`CartPoleSpec`, a JSON file): horizon ``T`` [s], step ``dt`` [s] and the
  weights of

  .. math::
      J = \\sum_{k=0}^{N-1} dt \\left(\\tfrac12 e_k^T Q e_k + \\tfrac12 u_k^T R_u u_k\\right)
          + \\tfrac12 e_N^T P e_N,\\qquad e = x \\ominus x_{goal},

  on the tangent ordering ``(x_c, theta, xdot_c, thetadot)``, ``u`` the cart force [N]. The bench
  writes it from its own :class:`~nvc_pin.ControlProblem`, so both sides solve one problem; the
  floats travel as JSON's shortest round-trip decimals (exact). :func:`table2` is Table II's
  (``T = 2.2 s``, ``Q`` only).
* The plant (:func:`plant_step`): ``substeps`` steps of RK4 or semi-implicit Euler of the
  continuous dynamics ``vdot = aba(q, v, (u, 0))`` per control period, the same formulas as
  :class:`~nvc_pin.dynamics.discretization.RK4` / :class:`~nvc_pin.SemiImplicitEuler`.
* The reference controls (:func:`reference_controls`): the open-loop sequence whose cost
  ``J`` and plant trajectory both sides compute, to check that they agree before a time is compared.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: plant integrators of :func:`plant_step`
PLANT_SCHEMES = ("rk4", "euler")


@dataclass(frozen=True)
class CartPoleSpec:
    """The cart-pole problem both sides solve (see the module's notes).

    Attributes:
        horizon: ``T`` [s]; dt: step = control period [s]; ``N = T / dt``.
        Q: running state weight (4, 4) [cost/(unit^2 s)].
        R_u: running control weight (1, 1) [cost/(N^2 s)], or ``None`` (no control cost).
        P: terminal weight (4, 4) [cost/unit^2], or ``None`` (no terminal cost).
        x_goal: goal state (5,) ``(x_c, cos theta, sin theta, xdot_c, thetadot)``.
        name: a label for the tables.
    """

    horizon: float
    dt: float
    Q: np.ndarray
    R_u: np.ndarray | None
    P: np.ndarray | None
    x_goal: np.ndarray
    name: str = ""

    @property
    def N(self) -> int:
        """Steps of the horizon."""
        return int(round(self.horizon / self.dt))

    def to_dict(self) -> dict:
        """JSON-ready (matrices as nested lists)."""
        def mat(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()

        return {"name": self.name, "horizon_s": float(self.horizon), "dt_s": float(self.dt), "N": self.N,
                "Q": mat(self.Q), "R_u": mat(self.R_u), "P": mat(self.P), "x_goal": mat(self.x_goal)}

    @classmethod
    def from_dict(cls, d: dict) -> CartPoleSpec:
        """The inverse of :meth:`to_dict`, checked.

        Raises:
            ValueError: a missing key, a non-positive ``T`` or ``dt``, ``T`` not a whole number of
                steps, a matrix of the wrong shape, a non-finite entry, or a weight that is not
                symmetric positive semidefinite.
        """
        missing = [k for k in ("horizon_s", "dt_s", "Q", "R_u", "P", "x_goal") if k not in d]
        if missing:
            raise ValueError(f"problem spec: missing {', '.join(missing)} (keys: horizon_s, dt_s, Q, R_u, P, x_goal)")
        T, dt = float(d["horizon_s"]), float(d["dt_s"])
        if not (math.isfinite(T) and math.isfinite(dt) and T > 0 and dt > 0):
            raise ValueError(f"problem spec: horizon_s = {T}, dt_s = {dt}; both must be > 0 [s]")
        if abs(T / dt - round(T / dt)) > 1e-9 * T / dt:
            raise ValueError(f"problem spec: horizon_s = {T} is not a whole number of steps dt_s = {dt}")
        x_goal = np.asarray(d["x_goal"], dtype=float)
        if x_goal.shape != (5,) or not np.all(np.isfinite(x_goal)):
            raise ValueError(f"problem spec: x_goal of shape {x_goal.shape}, expected 5 finite numbers")
        return cls(T, dt, _weight(d["Q"], 4, "Q"), _weight(d["R_u"], 1, "R_u", optional=True),
                   _weight(d["P"], 4, "P", optional=True), x_goal, str(d.get("name", "")))

    def write(self, path: str) -> None:
        """Write the JSON file the peer reads with ``--problem``."""
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh)

    @classmethod
    def read(cls, path: str) -> CartPoleSpec:
        """Read a file of :meth:`write` (:class:`ValueError` when it is not a valid spec)."""
        with open(path, encoding="utf-8") as fh:
            return cls.from_dict(json.load(fh))


def _weight(value, n: int, name: str, optional: bool = False) -> np.ndarray | None:
    if value is None:
        if optional:
            return None
        raise ValueError(f"problem spec: {name} is required ({n}x{n})")
    W = np.asarray(value, dtype=float)
    if W.shape != (n, n) or not np.all(np.isfinite(W)):
        raise ValueError(f"problem spec: {name} of shape {W.shape}, expected ({n}, {n}) finite numbers")
    if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(W).max())):
        raise ValueError(f"problem spec: {name} is not symmetric")
    if np.linalg.eigvalsh(W).min() < -1e-12 * max(1.0, np.abs(W).max()):
        raise ValueError(f"problem spec: {name} is not positive semidefinite")
    return W


def table2(model: pin.Model) -> CartPoleSpec:
    """Table II's problem: ``T = 2.2 s``, ``dt = 5 ms``, ``Q = diag(2e4, 3e4, 0, 0)``, no control
    or terminal cost, goal upright at ``x_c = 0`` at rest."""
    return CartPoleSpec(2.2, 0.005, np.diag([2e4, 3e4, 0.0, 0.0]), None, None,
                        np.concatenate([pin.neutral(model), np.zeros(model.nv)]), "Table II")


def x_hanging(model: pin.Model) -> np.ndarray:
    """``theta = pi`` (hanging), ``x_c = 0``, at rest."""
    q = pin.integrate(model, pin.neutral(model), np.array([0.0, math.pi]))
    return np.concatenate([q, np.zeros(model.nv)])


def _oplus(model: pin.Model, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    nq, nv = model.nq, model.nv
    return np.concatenate([pin.integrate(model, x[:nq], dx[:nv]), x[nq:] + dx[nv:]])


def plant_step(model: pin.Model, data: pin.Data, x: np.ndarray, u_cart: float, period: float,
               scheme: str = "rk4", substeps: int = 5) -> np.ndarray:
    """The plant's state one control period after ``x`` (5,) under the cart force ``u_cart`` [N]
    held constant (the hinge unactuated): ``substeps`` steps of ``period / substeps`` [s].

    Args:
        scheme: ``"rk4"``: classical RK4 on the manifold (stages at ``x (+) c h k_i``); ``"euler"``:
            semi-implicit Euler ``v' = v + h a``, ``q' = q (+) h v'`` (with one substep, the
            controllers' own model).

    Raises:
        ValueError: an unknown ``scheme`` or ``substeps < 1``.
    """
    if scheme not in PLANT_SCHEMES or substeps < 1:
        raise ValueError(f"plant: scheme {scheme!r}, substeps {substeps}; expected one of {PLANT_SCHEMES}, >= 1")
    nq = model.nq
    tau = np.array([float(u_cart), 0.0])
    h = period / substeps

    def f(z):
        return np.concatenate([z[nq:], pin.aba(model, data, z[:nq], z[nq:], tau)])

    for _ in range(substeps):
        if scheme == "euler":
            v = x[nq:] + h * pin.aba(model, data, x[:nq], x[nq:], tau)
            x = np.concatenate([pin.integrate(model, x[:nq], h * v), v])
            continue
        k1 = f(x)
        k2 = f(_oplus(model, x, 0.5 * h * k1))
        k3 = f(_oplus(model, x, 0.5 * h * k2))
        k4 = f(_oplus(model, x, h * k3))
        x = _oplus(model, x, h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    return x


def reference_controls(N: int, u_max: float) -> np.ndarray:
    """The cart forces (N,) [N] of the agreement check: ``u_k = 0.5 u_max sin(0.02 k)``."""
    return 0.5 * u_max * np.sin(0.02 * np.arange(N))


def plant_reference(model: pin.Model, u_max: float, period: float, steps: int, scheme: str,
                    substeps: int) -> np.ndarray:
    """The plant's state (5,) after ``steps`` periods of :func:`reference_controls` from hanging at rest."""
    data = model.createData()
    x = x_hanging(model)
    for u in reference_controls(steps, u_max):
        x = plant_step(model, data, x, u, period, scheme, substeps)
    return x
