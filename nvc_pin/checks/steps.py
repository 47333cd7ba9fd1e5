"""The smooth quantities: ABA's derivatives and the step Jacobians ``F_x``, ``F_u`` of a discretization.

* ABA (:class:`~nvc_pin.dynamics.continuous.Dynamics`): ``da/dq`` [1/s^2], ``da/dv`` [1/s] and
  ``da/du`` [(m/s^2 or rad/s^2) per unit u] against central differences of ``a(q, v, u)``,
  ``q`` perturbed by ``pin.integrate``.
* A step ``x' = F(x, u)`` (:class:`~nvc_pin.dynamics.discretization_base.Discretization`): ``F_x``
  (2nv x 2nv, tangent ordering ``(dq, dv)``) and ``F_u`` (2nv x nu) against central differences of
  ``F(x (+) dx, u + du) (-) F(x, u)``, where ``(+)``/``(-)`` are the state manifold's integrate and
  difference (:class:`~nvc_pin.model.manifold.StateManifold`; continuous joints by ``atan2``,
  :mod:`.tangent`). The analytic side is the path under
  test: the per-step reference ``step_jacobians``, or one step of the horizon sweep
  ``rollout_jacobians`` (pure Python, compiled, or on the generated step).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..dynamics.continuous import Dynamics
from ..dynamics.discretization_base import Discretization
from ..model.manifold import StateManifold
from ..model.robot import Robot
from .fd import PROBE_POINTS, CentralDifference, central_difference, jacobian_noise, rounding_magnitude, tolerance
from .names import input_names, tangent_names, velocity_names
from .report import DerivativeRow, RowBuilder
from .samples import (
    control_sizes,
    generator,
    random_control,
    random_state,
    state_values,
    tangent_sizes,
)
from .tangent import TangentDifference

#: ``(x, u) -> (x', F_x, F_u)``: how a path gives one step's Jacobians
StepJacobians = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def columns(fd: CentralDifference, cols: slice) -> CentralDifference:
    """The columns ``cols`` of a central difference."""
    return CentralDifference(fd.D[:, cols], fd.truncation[:, cols], fd.h[cols], fd.noise)


def aba_rows(
    robot: Robot, seed: int, states: int, safety: float, dynamics=None, points=None, name: str = "aba"
) -> list[DerivativeRow]:
    """``da/dq``, ``da/dv``, ``da/du`` of ``dynamics.derivatives`` against central differences of
    ``dynamics.acceleration`` (default :class:`~nvc_pin.dynamics.continuous.Dynamics`: ABA; the
    stance dynamics of :mod:`nvc_pin.dynamics.hybrid.contact` have the same two methods) at
    ``points`` ``(x, u)``, default ``states`` random ones; rows ``"<name> da/dq"``, ..."""
    dyn = Dynamics(robot) if dynamics is None else dynamics
    model, nq, nv = robot.model, robot.nq, robot.nv
    blocks = {"q": slice(0, nv), "v": slice(nv, 2 * nv), "u": slice(2 * nv, None)}
    builders = {k: RowBuilder(f"{name} da/d{k}", f"da/d{k}") for k in blocks}
    outputs = [f"a:{j}" for j in velocity_names(robot)]
    inputs = tangent_names(robot) + input_names(robot)
    for s, (x, u) in enumerate(random_points(robot, "aba", seed, states) if points is None else points):
        q, v = x[:nq], x[nq:]
        a, A, Bv, M = dyn.derivatives(q, v, u)
        J = np.hstack([A, Bv, M])

        def f(dz, q=q, v=v, u=u):
            return dyn.acceleration(pin.integrate(model, q, dz[:nv]), v + dz[nv : 2 * nv], u + dz[2 * nv :])

        sizes = np.concatenate([tangent_sizes(robot, x), control_sizes(robot, u)])
        fd = central_difference(f, sizes, seed=s)

        def jac(dz, q=q, v=v, u=u):
            out = dyn.derivatives(pin.integrate(model, q, dz[:nv]), v + dz[nv : 2 * nv], u + dz[2 * nv :])
            return np.hstack(out[1:])

        E = jacobian_noise(jac, sizes, seed=s, points=PROBE_POINTS)  # ABA's Jacobians are cheap
        tol = tolerance(fd, rounding_magnitude(np.abs(a), J, sizes), safety, E)
        for key, cols in blocks.items():
            builders[key].add(s, J[:, cols], columns(fd, cols), tol[:, cols], outputs, inputs[cols])
    return [b.row() for b in builders.values()]


def state_map_row(
    robot: Robot,
    quantity: str,
    symbol: str,
    points: list[np.ndarray],
    value: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    safety: float,
) -> DerivativeRow:
    """The row of a map of the state ``y = g(x)`` (a reset, an impact): ``jacobian(x) -> (y, D)``,
    ``D`` (2nv, 2nv) on the tangent spaces, against central differences of ``value`` at ``points``."""
    S, minus, row = StateManifold(robot), TangentDifference(robot), RowBuilder(quantity, symbol)
    names = tangent_names(robot)
    for s, x in enumerate(points):
        y0, D = jacobian(x)
        sizes = tangent_sizes(robot, x)
        fd = central_difference(lambda dz, x=x, y0=y0: minus(y0, value(S.integrate(x, dz))), sizes, seed=s)
        E = jacobian_noise(lambda dz, x=x: jacobian(S.integrate(x, dz))[1], sizes, seed=s)
        tol = tolerance(fd, rounding_magnitude(state_values(robot, y0), D, sizes), safety, E)
        row.add(s, D, fd, tol, names, names)
    return row.row()


def sweep_jacobians(disc: Discretization) -> StepJacobians:
    """One step of ``disc``'s horizon sweep (``rollout_jacobians`` over ``N = 1``), as fresh arrays."""

    def jac(x, u):
        X, Fx, Fu = disc.rollout_jacobians(np.asarray(x, dtype=float), np.atleast_2d(u).astype(float))
        return X[1].copy(), Fx[0].copy(), Fu[0].copy()

    return jac


def random_points(robot: Robot, key: str, seed: int, states: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``states`` random ``(x, u)`` drawn under ``key`` (the same key gives the same points)."""
    points = []
    for s in range(states):
        rng = generator(seed, key, s)
        points.append((random_state(robot, rng), random_control(robot, rng)))
    return points


class StepCheck:
    """The central differences of one discretization's step at given points, made once and
    compared with the Jacobians of every path that shares that step (see :meth:`rows`).

    Args:
        robot: the robot; disc: the discretization whose ``step`` is differentiated.
        points: the ``(x, u)`` to check at (:func:`random_points`); safety: :data:`~.fd.SAFETY`.
    """

    def __init__(self, robot: Robot, disc: Discretization, points: list[tuple[np.ndarray, np.ndarray]], safety: float):
        self.robot, self.disc, self.safety = robot, disc, safety
        self.manifold, self.minus = StateManifold(robot), TangentDifference(robot)
        self.points = [(x, u, self._difference(x, u, s)) for s, (x, u) in enumerate(points)]

    def _difference(self, x: np.ndarray, u: np.ndarray, seed: int):
        S, ndx = self.manifold, self.robot.ndx
        y0 = self.disc.step(x, u)

        def f(dz):
            return self.minus(y0, self.disc.step(S.integrate(x, dz[:ndx]), u + dz[ndx:]))

        sizes = np.concatenate([tangent_sizes(self.robot, x), control_sizes(self.robot, u)])
        return y0, sizes, central_difference(f, sizes, seed=seed)

    def _jacobian_noise(self, jacobians: StepJacobians, x: np.ndarray, u: np.ndarray, sizes: np.ndarray,
                        seed: int) -> np.ndarray:  # fmt: skip
        """``E`` of :mod:`.fd`: the noise of ``[F_x F_u]`` of ``jacobians`` about ``(x, u)``."""
        S, ndx = self.manifold, self.robot.ndx

        def jac(dz):
            return np.hstack(jacobians(S.integrate(x, dz[:ndx]), u + dz[ndx:])[1:])

        return jacobian_noise(jac, sizes, seed)

    def rows(self, name: str, path: str, jacobians: StepJacobians) -> list[DerivativeRow]:
        """``F_x`` and ``F_u`` of ``jacobians`` against the stored differences: rows ``"<name> F_x <path>"``.

        Args:
            name, path: the quantity and the path in the row (``"euler"``, ``"(compiled)"``).
            jacobians: ``(x, u) -> (x', F_x, F_u)`` of the path under test.
        """
        robot, ndx = self.robot, self.robot.ndx
        fx, fu = RowBuilder(f"{name} F_x {path}".strip(), "F_x"), RowBuilder(f"{name} F_u {path}".strip(), "F_u")
        outputs, states_in, controls_in = tangent_names(robot), tangent_names(robot), input_names(robot)
        for s, (x, u, (y0, sizes, fd)) in enumerate(self.points):
            _, Fx, Fu = jacobians(x, u)
            J = np.hstack([Fx, Fu])
            E = self._jacobian_noise(jacobians, x, u, sizes, s)
            tol = tolerance(fd, rounding_magnitude(state_values(robot, y0), J, sizes), self.safety, E)
            fx.add(s, Fx, columns(fd, slice(0, ndx)), tol[:, :ndx], outputs, states_in)
            fu.add(s, Fu, columns(fd, slice(ndx, None)), tol[:, ndx:], outputs, controls_in)
        return [fx.row(), fu.row()]
