"""The torque between two control updates: the feedback rollout's own law, at the torque rate.

After an update the controller holds the plan ``v`` (N, nu) on model steps of ``dt`` [s] and, on the
feedback rollout (:mod:`~nvc_pin.control.feedback_rollout`), the gains ``K`` (N, nu, 2 nv) along the
nominal ``xbar`` (N+1, nx). One update period ``ts = m dt`` (``m = 1`` for the controllers of
:func:`~nvc_pin.sim.closed_loop.simulate`; the legged controller updates every ``m`` model steps) is
cut into ``M`` torque samples; sample ``i`` starts ``s_i = i ts / M`` [s] after the update and holds

.. math::
    u_i(x) = \\mathrm{sat}(v_j + K_j (x \\ominus \\bar x(s_i))),\\qquad j = \\lfloor s_i / dt \\rfloor,

with ``xbar(s)`` interpolated on the manifold between ``xbar_j`` and ``xbar_{j+1}`` (``pin.interpolate``
for ``q``, linear for ``v``) and ``x`` the state measured at the sample. On the nominal at ``s = 0`` it
is the rollout's first control, the control the update returned. A law applied ``d`` periods after
its update (an actuation delay) reads the plan at ``s + d ts``: the nominal of the time it acts at.

Two laws, both ``law(i, x) -> u`` (nu,) [N or N m] for ``i = 0 .. M-1``:

* :class:`HeldTorque`: a zero-order hold of one control (controllers without gains);
* :class:`FeedbackTorque`: the law above; the interpolated nominals, the feedforwards and the gains of
  every sample are taken once, when it is made, so a call is one manifold difference, one
  matrix-vector product and a clip.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..exceptions import InvalidParameter
from ..validation import check_count


class HeldTorque:
    """A zero-order hold: ``law(i, x) = u`` at every sample ``i``, whatever ``x``.

    Args:
        u: the control (nu,) [N or N m] held.
    """

    def __init__(self, u: npt.ArrayLike):
        self.u = np.array(u, dtype=float)

    def __call__(self, i: int, x: np.ndarray) -> np.ndarray:
        """The held control (nu,) (the same array at every call: do not write into it)."""
        return self.u


def interpolated_nominal(model: pin.Model, a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """The state (nq+nv,) at the fraction ``s`` in ``[0, 1]`` of the way from ``a`` to ``b``:
    ``pin.interpolate`` of the configurations, the velocities linearly."""
    nq = model.nq
    return np.concatenate([pin.interpolate(model, a[:nq], b[:nq], s), (1 - s) * a[nq:] + s * b[nq:]])


class FeedbackTorque:
    """``u_i(x) = clip(v_j + K_j (x (-) xbar(s_i)), lo, hi)`` over one update period (see the module).

    Args:
        model: the Pinocchio model of the nominal's configurations (``pin.interpolate``).
        manifold: the state manifold of ``x (-) xbar`` (the cost model's,
            :class:`~nvc_pin.model.manifold.StateManifold`).
        V: the plan (N, nu) [N or N m]; K: the gains (N, nu, 2 nv); Xbar: the nominal (N+1, nq+nv).
        samples: torque samples ``M`` per update period, >= 1.
        lo, hi: the control limits (nu,).
        steps_per_period: model steps ``m`` per update period, >= 1.
        first_period: the period of the plan this law covers (``d``: an actuation delay of ``d``
            periods), >= 0.

    Attributes:
        samples: ``M``; steps: the model step ``j`` of each sample (M,); nominal: ``xbar(s_i)`` (M, nx).

    Raises:
        InvalidParameter: a count out of range, or a period beyond the plan's horizon.

    A state that is not finite (a plant that blew up), or so far off the nominal that the feedback
    overflows, gets zero torque: the closed loop then records the divergence at the period's end.
    """

    def __init__(self, model: pin.Model, manifold, V: np.ndarray, K: np.ndarray, Xbar: np.ndarray, samples: int,
                 lo: np.ndarray, hi: np.ndarray, steps_per_period: int = 1, first_period: int = 0):
        M = self.samples = check_count("samples", samples, 1)
        m = check_count("steps_per_period", steps_per_period, 1)
        d = check_count("first_period", first_period, 0)
        N = V.shape[0]
        if (d + 1) * m > N:
            raise InvalidParameter("first_period (the actuation delay)", d,
                                   f"fewer than {N // m} update periods (the plan's horizon of {N} model steps)")
        self.steps = np.empty(M, dtype=int)
        self.nominal = np.empty((M, Xbar.shape[1]))
        for i in range(M):
            j, r = divmod(i * m, M)  # sample i starts the fraction r / M into model step j of this period
            j += d * m
            self.steps[i] = j
            self.nominal[i] = interpolated_nominal(model, Xbar[j], Xbar[j + 1], r / M)
        self._v = V[self.steps].copy()
        self._K = K[self.steps].copy()
        self._lo, self._hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
        self._difference = manifold.difference
        self._zero = np.zeros(V.shape[1])

    def __call__(self, i: int, x: np.ndarray) -> np.ndarray:
        """The torque (nu,) of sample ``i`` (``0 .. samples - 1``) at the measured state ``x`` (nq+nv,).

        Raises:
            InvalidParameter: a sample index out of range.
        """
        if not 0 <= i < self.samples:
            raise InvalidParameter("sample", i, f"an index 0 .. {self.samples - 1} of this law's samples")
        if not np.isfinite(x).all():
            return self._zero.copy()
        with np.errstate(over="ignore", invalid="ignore"):
            u = np.clip(self._v[i] + self._K[i] @ self._difference(self.nominal[i], x), self._lo, self._hi)
        return u if np.isfinite(u).all() else self._zero.copy()
