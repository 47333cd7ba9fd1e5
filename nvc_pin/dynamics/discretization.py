"""Discrete dynamics ``x[k+1] = F(x[k], u[k])`` and their exact tangent-space Jacobians.

Two schemes, both on the configuration manifold:

* :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler` (default): ``v' = v + dt a(q, v, u)``,
  ``q' = q (+) dt v'``.
* :class:`~nvc_pin.dynamics.rk4.RK4`: classical Runge-Kutta with stage states ``x (+) c dt k``
  (exact RK4 on flat models), differentiated stage by stage.

Jacobians ``F_x`` (2nv x 2nv) and ``F_u`` (2nv x nu) use the tangent ordering ``(dq, dv)`` and
Pinocchio's local perturbations, ``pin.dIntegrate`` included. Each scheme offers a slow per-step
reference (``step_jacobians``) and fast horizon sweeps (``rollout``, ``rollout_jacobians``) that
reuse one ``pin.Data`` and preallocated buffers (:class:`~nvc_pin.dynamics.buffers.SweepBuffers`);
tests check the two agree. Every scheme satisfies the contract
:class:`~nvc_pin.dynamics.discretization_base.Discretization`; :func:`make_discretization` makes one
by name.
"""

from __future__ import annotations

from typing import Literal

from ..backends.choice import check_backend
from ..exceptions import InvalidParameter, NativeUnavailable
from ..model.robot import Robot
from .buffers import SweepBuffers
from .discretization_base import Discretization
from .euler import SemiImplicitEuler, assemble_euler_jacobians
from .rk4 import RK4

__all__ = [
    "RK4", "SCHEMES", "Discretization", "SemiImplicitEuler", "SweepBuffers", "assemble_euler_jacobians",
    "make_discretization",
]

#: the schemes by name
SCHEMES = {"euler": SemiImplicitEuler, "rk4": RK4}


def make_discretization(robot: Robot, dt: float, scheme: Literal["euler", "rk4"] = "euler", *, backend: str = "auto",
                        generated: bool | Literal["auto"] = False) -> Discretization:
    """A discretization by name.

    Args:
        robot: the robot; dt: step [s].
        scheme: ``"euler"`` (semi-implicit, :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`) or
            ``"rk4"`` (:class:`~nvc_pin.dynamics.rk4.RK4`).
        backend: ``"euler"``: its compiled sweeps (``"auto"``, ``"python"`` or ``"compiled"``, see
            :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`); RK4 runs in Python: ``"auto"`` or
            ``"python"``.
        generated: ``"euler"``: the model's generated step (``False``, ``"auto"`` or ``True``, see
            :class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`); another scheme takes ``False`` or ``"auto"``.

    Raises:
        InvalidParameter: an unknown scheme or backend, or ``generated=True`` with a scheme other than
            ``"euler"``.
        NativeUnavailable: ``backend="compiled"`` without the compiled sweeps, or with ``"rk4"``.
    """
    if scheme not in SCHEMES:
        raise InvalidParameter("scheme", scheme, f"one of {sorted(SCHEMES)}")
    if scheme == "euler":
        return SemiImplicitEuler(robot, dt, backend=backend, generated=generated)
    if check_backend(backend, "make_discretization") == "compiled":
        raise NativeUnavailable(f"make_discretization(scheme={scheme!r}) backend='compiled': {scheme} has no "
                                "compiled sweeps (backend 'auto' or 'python', or scheme 'euler')")
    if generated is True:
        raise InvalidParameter("generated", generated, f'False or "auto" with scheme {scheme!r} (the generated step '
                               'is semi-implicit Euler\'s)')
    return SCHEMES[scheme](robot, dt)
