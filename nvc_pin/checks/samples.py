"""The random points the derivatives are checked at (states, controls, costs, from fixed seeds),
the sizes of their coordinates, and the step ``dt`` they are stepped with.

Each quantity draws from its own generator, seeded by ``(seed, quantity, state)``, so a row's
states do not depend on which other rows ran (a compiled path that is absent does not move the
others' draws).

The step: a discretization's Jacobian can be checked by finite differences only where the step
resolves the model's fastest mode ``omega`` [rad/s] (:func:`fastest_mode`); past ``omega dt ~ 1``
an RK4 step's stages grow without bound. :func:`check_step` keeps ``dt`` when ``omega dt <=``
:data:`MAX_OMEGA_DT` and otherwise takes the largest of 1, 2, 5 x 10^k s below
``0.5 / omega`` (iCub's neck, links with mass but no rotational inertia: ``omega`` = 1100 rad/s).
"""

from __future__ import annotations

import weakref
import zlib

import numpy as np
import pinocchio as pin

from ..dynamics.continuous import Dynamics
from ..model.manifold import StateManifold
from ..model.robot import Robot
from ..ocp.cost import QuadraticCost

#: the largest ``omega dt`` a check steps with (see the module)
MAX_OMEGA_DT = 1.0


def generator(seed: int, quantity: str, state: int) -> np.random.Generator:
    """The generator of state ``state`` of ``quantity`` under ``seed`` (a stable hash of the name)."""
    return np.random.default_rng([seed, zlib.crc32(quantity.encode()), state])


def input_inertia(robot: Robot) -> np.ndarray:
    """``diag(B^T M(q0) B)`` (nu,) [kg or kg m^2] at the neutral configuration ``q0``: the inertia each
    input drives. An input of that many N (N m) gives its joint an acceleration of about 1 m/s^2
    (rad/s^2), so controls scaled by it move light and heavy links alike. Computed once per robot."""
    cached = _INERTIA.get(robot)
    if cached is not None:
        return cached
    model = robot.model
    M = pin.crba(model, model.createData(), pin.neutral(model))
    M = 0.5 * (M + M.T)
    B = robot.actuation
    out = np.maximum(np.einsum("ji,jk,ki->i", B, M, B), 1e-12)
    out.setflags(write=False)
    _INERTIA[robot] = out
    return out


#: :func:`input_inertia` of each live robot
_INERTIA: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def random_state(robot: Robot, rng: np.random.Generator, velocity_scale: float = 1.0) -> np.ndarray:
    """A random state inside the joint limits with normal velocities [rad/s, m/s]
    (:meth:`~nvc_pin.model.manifold.StateManifold.random_state`)."""
    return StateManifold(robot).random_state(rng, velocity_scale)


def random_control(robot: Robot, rng: np.random.Generator, size: tuple[int, ...] = ()) -> np.ndarray:
    """Random controls (``size`` + (nu,)) that give accelerations of order 1-3 on every joint."""
    return input_inertia(robot) * rng.normal(0.0, 2.0, size + (robot.nu,))


def random_cost(robot: Robot, rng: np.random.Generator) -> QuadraticCost:
    """A :class:`~nvc_pin.ocp.cost.QuadraticCost` with random diagonal weights: ``Q``, ``P`` in
    U(0.5, 2) on every tangent coordinate, ``R_u`` in U(0.5, 2) over the input's inertia squared
    (so a control's cost is of the order of a state error's), a random goal at rest."""
    scale = input_inertia(robot)
    return QuadraticCost(
        robot,
        Q=rng.uniform(0.5, 2.0, robot.ndx),
        x_goal=random_state(robot, rng, 0.0),
        P=rng.uniform(0.5, 2.0, robot.ndx),
        R_u=rng.uniform(0.5, 2.0, robot.nu) / scale**2,
    )


def control_sizes(robot: Robot, U: np.ndarray) -> np.ndarray:
    """``s = max(|u|, diag(B^T M B))`` (same shape as ``U``, (..., nu)) [N or N m]: the size of each
    control, at least the torque that gives its joint 1 rad/s^2 (a finger's is 1e-5 N m, a hip's 10)."""
    return np.maximum(np.abs(U), input_inertia(robot))


def tangent_sizes(robot: Robot, x: np.ndarray) -> np.ndarray:
    """``s_k = max(1, |y_k|)`` (2 nv,) of a state's tangent coordinates, ``|y_k|`` from :func:`state_values`."""
    return np.maximum(1.0, state_values(robot, x))


def state_values(robot: Robot, x: np.ndarray) -> np.ndarray:
    """``|y_i|`` (2 nv,) of a state as an output: per position coordinate the largest ``|q|`` entry
    of its joint (what ``pin.difference`` rounds), per velocity ``|v_i|``."""
    model = robot.model
    out = np.abs(np.concatenate([np.zeros(robot.nv), x[robot.nq :]]))
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        out[j.idx_v : j.idx_v + j.nv] = np.abs(x[j.idx_q : j.idx_q + j.nq]).max()
    return out


def fastest_mode(robot: Robot, points: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """``omega`` [rad/s]: over ``points`` ``(x, u)``, the largest of the spectral radius of ``da/dv``
    [1/s] and the square root of that of ``da/dq`` [1/s^2]."""
    dyn, nq = Dynamics(robot), robot.nq
    omega = 0.0
    for x, u in points:
        _, A, Bv, _ = dyn.derivatives(x[:nq], x[nq:], u)
        if np.isfinite(A).all() and np.isfinite(Bv).all():
            omega = max(
                omega, float(np.abs(np.linalg.eigvals(Bv)).max()), float(np.sqrt(np.abs(np.linalg.eigvals(A)).max()))
            )
    return omega


def check_step(robot: Robot, dt: float, points: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, str | None]:
    """``(dt, note)``: the step to check with (see the module) and, when it is not ``dt``, why."""
    omega = fastest_mode(robot, points)
    if omega * dt <= MAX_OMEGA_DT:
        return dt, None
    limit = 0.5 / omega
    exponent = np.floor(np.log10(limit))
    step = max(m * 10.0**exponent for m in (1.0, 2.0, 5.0) if m * 10.0**exponent <= limit)
    return float(step), (
        f"dt = {step:g} s instead of {dt:g} s: the model's fastest mode is {omega:.0f} rad/s "
        f"(omega dt <= {MAX_OMEGA_DT:g} for a step that finite differences can follow)"
    )
