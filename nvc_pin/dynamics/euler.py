"""Semi-implicit (symplectic) Euler on the configuration manifold: :class:`SemiImplicitEuler`.

.. math::  v' = v + dt\\, a(q, v, u),\\qquad q' = q \\oplus dt\\, v'

with ``a`` from ABA. Its Jacobians (:func:`assemble_euler_jacobians`) use the tangent ordering
``(dq, dv)`` and Pinocchio's ``pin.dIntegrate``. The default scheme of nvc_pin: the plant,
the line-search rollouts and the derivative sweep of one discretization give bitwise-identical
states, whether they run in Python, in the compiled sweeps (:mod:`nvc_pin.backends.native`) or
on the model's generated step (:mod:`nvc_pin.backends.generated`).
"""

from __future__ import annotations

import os
import warnings
from typing import Literal

import numpy as np
import pinocchio as pin

from ..backends.choice import check_backend, compiled_module
from ..exceptions import InvalidParameter, NativeUnavailable
from ..model.manifold import StateManifold
from ..model.robot import Robot
from .buffers import SweepBuffers
from .discretization_base import Discretization


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Bitwise-equal arrays (``np.array_equal`` without its conversions; NaN is never equal)."""
    return a.shape == b.shape and bool((a == b).all())


#: ``pin.computeABADerivatives`` computes the acceleration with ABA in the WORLD convention;
#: every Euler path uses that same convention, so the plant, the line-search rollouts and
#: the derivative sweep produce bitwise-identical states (which the sweep's memo relies on).
_ABA_CONVENTION = pin.Convention.WORLD


class SemiImplicitEuler(Discretization):
    """``v' = v + dt a(q, v, u)``, ``q' = q (+) dt v'`` (symplectic Euler).

    The derivative sweep remembers its last two calls (two slots, the older one is
    overwritten): a call with ``x0`` equal to a remembered sweep's ``X[1]`` and ``U[:-1]``
    equal to its ``U[1:]`` (the receding-horizon shift of a plan under the nominal plant)
    reuses ``N - 1`` steps of ABA derivatives and computes only the last one, and a repeated
    call (the next iteration from an accepted candidate) reuses all of it. Two slots because
    a controller's step sweeps its default plan and then, speculatively, its first
    line-search candidate: whichever of the two becomes the plan, the next step finds it.
    Equality is exact (bitwise), so the result is the same as a full sweep. The arrays
    returned stay valid until the second call after.

    Args:
        robot: the robot; dt: step [s].
        backend: ``"auto"`` (default): the rollouts, derivative sweeps and costate passes in the
            compiled Euler sweeps (:mod:`nvc_pin.backends.native`, module ``euler_sweeps``) when they
            built, else in Python (the same states bit for bit, Jacobians to rounding);
            ``"python"``: the Python loops, the reference (and no generated step);
            ``"compiled"``: the compiled sweeps, or :class:`~nvc_pin.exceptions.NativeUnavailable`
            (:mod:`nvc_pin.backends.choice`).
        generated: use the model's generated step (:mod:`nvc_pin.backends.generated`) for every
            step, rollout and sweep, and (in :class:`~nvc_pin.ocp.problem.ControlProblem`) NVC's
            costates by its vector-Jacobian products. ``False`` (default): Pinocchio's compiled
            algorithms; ``"auto"``: the generated step when it can be made (flat models up to
            ``MAX_NV``, the compiled loops and CppADCodeGen present), else Pinocchio's;
            ``True``: the generated step or :class:`~nvc_pin.exceptions.NativeUnavailable`.
            The first use per model generates and compiles C (0.3 s for the cart-pole, 5 s
            for ur5: ``python benchmarks/bench_generated.py``; cached in ``$NVC_PIN_CACHE``),
            hence off by default; ``NVC_PIN_GENERATED=0`` turns ``"auto"`` off. Both give the same numbers
            to rounding; within one discretization every path uses the same one, so the
            plant, the rollouts and the sweeps stay bitwise consistent (the memo relies on it).
    """

    name = "euler"
    #: the derivative sweep reuses a shifted previous sweep (see the class docstring)
    shift_memo = True

    def __init__(self, robot: Robot, dt: float, *, backend: str = "auto", generated: bool | Literal["auto"] = False):
        super().__init__(robot, dt)
        check_backend(backend, "SemiImplicitEuler")
        if generated not in ("auto", True, False):
            raise InvalidParameter("generated", generated, '"auto", True or False')
        if generated == "auto" and os.environ.get("NVC_PIN_GENERATED", "1") == "0":
            generated = False
        self.memo_hits = 0
        self._slots: dict[int, list[SweepBuffers]] = {}
        self._native = compiled_module(backend, f"SemiImplicitEuler of robot {robot.name!r}")
        self._generated = None
        self._jacobian_failed = False
        if generated and self._native is not None:
            from ..backends.generated import generated_step

            self._generated = generated_step(robot.model, robot.is_flat)
        if generated is True and self._generated is None:
            from ..backends.generated import status

            reason = (status() if self._native is not None else "backend='python'" if backend == "python"
                      else "the compiled sweeps are off or did not build")
            raise NativeUnavailable(f"the generated step of robot {robot.name!r} is not available: {reason}")
        self._empty = np.zeros((0, robot.nv))
        self._tangents: tuple | None = None

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step from ``x`` (nq+nv,) with ``u`` (nu,)."""
        if self._generated is not None:
            return self._native.step_generated(self._generated.step, np.ascontiguousarray(x, dtype=float),
                                               self.B @ u, self.dt)
        nq = self.model.nq
        q, v = x[:nq].copy(), x[nq:].copy()
        a = pin.aba(self.model, self.data, q, v, self.B @ u, _ABA_CONVENTION)
        a *= self.dt
        vn = v + a
        return np.concatenate([pin.integrate(self.model, q, vn * self.dt), vn])

    def step_jacobians(self, x: np.ndarray, u: np.ndarray):
        """Slow reference: ``(x', F_x, F_u)`` of one step."""
        nq, nv, dt = self.model.nq, self.model.nv, self.dt
        q, v = x[:nq], x[nq:]
        a, A, Bv, M = self.dynamics.derivatives(q, v, u)
        vn = v + dt * a
        Jq = pin.dIntegrate(self.model, q, dt * vn, pin.ARG0)
        Jv = pin.dIntegrate(self.model, q, dt * vn, pin.ARG1)
        dvn_dx = np.hstack([dt * A, np.eye(nv) + dt * Bv])
        dvn_du = dt * M
        Fx = np.zeros((2 * nv, 2 * nv))
        Fx[nv:] = dvn_dx
        Fx[:nv] = dt * Jv @ dvn_dx
        Fx[:nv, :nv] += Jq
        Fu = np.vstack([dt * Jv @ dvn_du, dvn_du])
        return np.concatenate([pin.integrate(self.model, q, dt * vn), vn]), Fx, Fu

    def rollout(self, x0: np.ndarray, U: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Fast sweep with ``pin.aba`` only (no derivatives): line-search candidates.

        Each step's ``q`` and ``v`` are fresh arrays owned by Python (Pinocchio converts
        them faster than views) and are written into ``X`` once at the end.
        """
        model, data, dt = self.model, self.data, self.dt
        nq = model.nq
        N = U.shape[0]
        buf = self.buffers(N)
        X = buf.X if out is None else out
        tau = np.dot(U, self.B.T, out=buf.tau)
        if self._native is not None and X.flags.c_contiguous:
            X[0] = x0
            if self._generated is not None:
                self._native.rollout_generated(self._generated.step, tau, dt, X)
            else:
                self._native.rollout(model, data, tau, dt, X)
            return X
        q, v = x0[:nq].copy(), x0[nq:].copy()
        qs, vs = [q], [v]
        aba, integrate, conv = pin.aba, pin.integrate, _ABA_CONVENTION
        for k in range(N):
            a = aba(model, data, q, v, tau[k], conv)
            a *= dt
            v = v + a
            q = integrate(model, q, v * dt)
            qs.append(q)
            vs.append(v)
        X[:, :nq] = qs
        X[:, nq:] = vs
        return X

    def feedback_rollout(self, x0: np.ndarray, V: np.ndarray, K: np.ndarray, Xbar: np.ndarray, lo: np.ndarray,
                         hi: np.ndarray):
        """The pre-stabilised rollout ``u_k = clip(V_k + K_k (x_k (-) Xbar_k), lo, hi)`` in one
        compiled loop (:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`), on the
        step this discretization uses. Returns fresh ``(X, U, S)`` (``S`` = 1 where ``u`` was not
        clipped), or ``None`` without the compiled sweeps (then the caller steps in Python)."""
        if self._native is None:
            return None
        N, nu = V.shape
        X = np.empty((N + 1, self.robot.nx))
        X[0] = x0
        U, S = np.empty((N, nu)), np.empty((N, nu))
        step = 0 if self._generated is None else self._generated.step
        c = np.ascontiguousarray
        self._native.feedback_rollout(self.model, self.data, step, c(V, dtype=float), c(K).reshape(N * nu, -1),
                                      c(Xbar), self.B, lo, hi, self.dt, self._tangent_lists(), X, U, S)
        return X, U, S

    def _tangent_lists(self) -> tuple:
        """The flat tangent's index lists ``(lin_q, lin_v, so2_q, so2_v)`` of the compiled ``x (-) xbar``."""
        if self._tangents is None:
            self._tangents = tuple(np.ascontiguousarray(a, dtype=np.int32)
                                   for a in StateManifold(self.robot).index_lists)
        return self._tangents

    def feedback_costates(self, X: np.ndarray, U: np.ndarray, S: np.ndarray, K: np.ndarray, G: np.ndarray,
                          Gu: np.ndarray):
        """Costates of the pre-stabilised rollout ``(X, U, S)`` with gains ``K`` (N, nu, 2nv) by the
        generated step's vector-Jacobian products, without ``F_x``:
        ``g_k = S_k (F_u^T rho_{k+1} + Gu_k)``, ``rho_k = G_k + F_x^T rho_{k+1} + K_k^T g_k``.
        Returns fresh ``(rho, g)`` ((N+1, 2nv), (N, nu)), or ``None`` without the generated step."""
        if self._generated is None:
            return None
        N, nu = U.shape
        n = G.shape[1]
        rho, grad = np.empty((N + 1, n)), np.empty((N, nu))
        c = np.ascontiguousarray
        self._native.feedback_costates_vjp(self.model, self._generated.vjp, c(X), c(U, dtype=float), self.B, c(S),
                                           c(K).reshape(N * nu, n), c(G), c(Gu), self.dt, rho, grad)
        return rho, grad

    def _generated_jacobian(self) -> int | None:
        """The generated Jacobian's address (compiled on the first sweep), or ``None``: no
        generated step, a Jacobian too large to pay (:data:`~nvc_pin.backends.generated.JAC_MAX_BYTES`),
        or its compilation failed (with a warning once). Without it the sweep takes
        Pinocchio's analytic derivatives at the generated step's states."""
        gen = self._generated
        if gen is None or self._jacobian_failed:
            return None
        try:
            return gen.jac
        except Exception as exc:  # the sweep still works, on Pinocchio's algorithms
            self._jacobian_failed = True
            warnings.warn(f"nvc_pin: the generated Jacobian did not compile ({type(exc).__name__}: {exc}); "
                          "derivative sweeps use Pinocchio's algorithms", RuntimeWarning, stacklevel=3)
            return None

    def forget(self) -> None:
        """Drop the remembered sweeps: the next :meth:`rollout_jacobians` computes all of its
        steps (for timing a sweep, or after changing the model in place)."""
        for slots in self._slots.values():
            for buf in slots:
                buf.U_jac[:] = np.nan

    def _jacobian_slots(self, N: int) -> list[SweepBuffers]:
        """The two memo slots of horizon ``N``, most recently used first."""
        slots = self._slots.get(N)
        if slots is None:
            slots = self._slots[N] = [self.buffers(N), SweepBuffers(self.robot, N)]
        return slots

    def rollout_jacobians(self, x0: np.ndarray, U: np.ndarray):
        """Fast sweep with ``pin.computeABADerivatives``; Jacobians assembled in batch
        (or by the compiled sweep, which writes ``F_x``, ``F_u`` directly)."""
        N = U.shape[0]
        slots = self._jacobian_slots(N)
        for buf in slots:
            if same_bits(x0, buf.X_jac[0]) and same_bits(U, buf.U_jac):
                # the same sweep again (the next NVC iteration from an accepted first candidate)
                self.memo_hits += 1
                if buf is not slots[0]:
                    slots.reverse()
                return buf.X_jac, buf.Fx, buf.Fu
        hit = None
        if N > 1:
            hit = next((b for b in slots if same_bits(x0, b.X_jac[1]) and same_bits(U[:-1], b.U_jac[1:])), None)
        buf = hit if hit is not None else slots[1]  # a shift reuses its slot, a new sweep the older one
        if buf is not slots[0]:
            slots.reverse()
        X = buf.X_jac
        start = 0
        if hit is not None:
            # receding-horizon shift of a remembered sweep: reuse its first N - 1 steps
            X[:-1] = X[1:]
            shifted = (buf.Fx, buf.Fu) if self._native is not None else (buf.dadq, buf.dadv, buf.Minv, buf.Jq, buf.Jv)
            for arr in shifted:
                if arr is not None:
                    arr[:-1] = arr[1:]
            start = N - 1
            self.memo_hits += 1
        else:
            X[0] = x0
        buf.U_jac[:] = U
        if self._native is not None:
            n, nu = self.robot.ndx, self.robot.nu
            tau = np.dot(U, self.B.T, out=buf.tau)
            Fx, Fu = buf.Fx.reshape(N * n, n), buf.Fu.reshape(N * n, nu)
            jac = self._generated_jacobian()
            if jac is not None:
                self._native.sweep_generated(self._generated.step, jac, tau, self.B, self.dt, start, X, Fx, Fu)
            else:  # Pinocchio's derivatives (at the generated step's states, when there is one)
                step = self._generated.step if self._generated is not None else 0
                self._native.sweep(self.model, self.data, tau, self.B, self.dt, start, X, Fx, Fu, self.robot.is_flat,
                                   step)
        else:
            self._sweep(buf, U, start)
            self._assemble(buf)
        return X, buf.Fx, buf.Fu

    def _sweep(self, buf: SweepBuffers, U: np.ndarray, start: int) -> None:
        """Pure Python: ABA derivatives and states of steps ``start .. N-1`` from ``X_jac[start]``."""
        model, data, dt = self.model, self.data, self.dt
        nq = model.nq
        N = U.shape[0]
        X = buf.X_jac
        tau = np.dot(U, self.B.T, out=buf.tau)
        q, v = X[start, :nq].copy(), X[start, nq:].copy()
        qs, vs = [], []
        dadq, dadv, Minv = buf.dadq, buf.dadv, buf.Minv
        derivs, integrate, dint = pin.computeABADerivatives, pin.integrate, pin.dIntegrate
        flat = self.robot.is_flat
        for k in range(start, N):
            A, Bv, M = derivs(model, data, q, v, tau[k])
            dadq[k] = A
            dadv[k] = Bv
            Minv[k] = M
            a = data.ddq * dt
            v = v + a
            dq = v * dt
            if not flat:
                buf.Jq[k] = dint(model, q, dq, pin.ARG0)
                buf.Jv[k] = dint(model, q, dq, pin.ARG1)
            q = integrate(model, q, dq)
            qs.append(q)
            vs.append(v)
        X[start + 1 :, :nq] = qs
        X[start + 1 :, nq:] = vs

    def _assemble(self, buf: SweepBuffers) -> None:
        assemble_euler_jacobians(buf, self.dt, self.B)



def assemble_euler_jacobians(buf: SweepBuffers, dt: float, B: np.ndarray) -> None:
    """``F_x``, ``F_u`` of every semi-implicit Euler step from stored ABA derivatives (batched):
    ``dv'/dx = [dt A, I + dt Bv]``, ``dv'/du = dt Minv B``, ``dq'/dx = Jq [I 0] + dt Jv dv'/dx``
    (``Jq = Jv = I`` when ``buf.Jq`` is ``None``, flat models). ``buf`` holds ``dadq``,
    ``dadv``, ``Minv`` (N, nv, nv), ``Jq``, ``Jv`` and the outputs ``Fx``, ``Fu``."""
    nv = buf.dadq.shape[1]
    Fx, Fu = buf.Fx, buf.Fu
    eye = np.eye(nv)
    np.multiply(buf.dadq, dt, out=Fx[:, nv:, :nv])
    np.multiply(buf.dadv, dt, out=Fx[:, nv:, nv:])
    Fx[:, nv:, nv:] += eye
    np.matmul(buf.Minv, B, out=Fu[:, nv:])
    Fu[:, nv:] *= dt
    if buf.Jq is None:
        np.multiply(Fx[:, nv:], dt, out=Fx[:, :nv])
        Fx[:, :nv, :nv] += eye
        np.multiply(Fu[:, nv:], dt, out=Fu[:, :nv])
    else:
        np.matmul(buf.Jv, Fx[:, nv:], out=Fx[:, :nv])
        Fx[:, :nv] *= dt
        Fx[:, :nv, :nv] += buf.Jq
        np.matmul(buf.Jv, Fu[:, nv:], out=Fu[:, :nv])
        Fu[:, :nv] *= dt
