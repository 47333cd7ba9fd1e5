"""Torques at a rate finer than the control period: what a plant's ``step_with(law, x, samples)`` shares.

A plant integrates each control period in ``steps`` internal steps (RK4 substeps, MuJoCo steps). A
torque law ``u = law(i, x)`` (:mod:`~nvc_pin.control.torque_law`) is sampled ``samples`` times per period,
at the start of every ``steps / samples`` internal steps, from the state there, and held over them.
A torque rate ``r`` [Hz] is ``samples = ts r`` per period of ``ts`` [s]; it must be a whole number that
divides ``steps`` (the torque's period a whole number of the plant's steps).

* :class:`TorquePlant`: a plant that takes a law (``steps_per_period``, ``torque_samples``, ``step_with``);
* :func:`torque_samples`: the samples of a rate, checked against a plant's steps;
* :func:`steps_per_sample`: a plant's internal steps per sample, checked;
* :func:`checked_torque`: one call of the law, its torque checked (shape, finite).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from ...exceptions import InvalidParameter, NonFiniteError, ShapeError
from ...validation import check_count, positive_float
from .base import Plant

#: ``law(i, x) -> u``: the torque (nu,) of sample ``i`` of the period at the state ``x`` (nq+nv,)
TorqueLaw = Callable[[int, np.ndarray], npt.ArrayLike]


@runtime_checkable
class TorquePlant(Plant, Protocol):
    """A plant that applies a torque law at a rate finer than the control period.

    Attributes:
        steps_per_period: the plant's internal integration steps per control period.
    """

    @property
    def steps_per_period(self) -> int: ...

    def torque_samples(self, rate: float) -> int:
        """Torque samples per period of the rate ``rate`` [Hz] (:func:`torque_samples`)."""
        ...

    def step_with(self, law: TorqueLaw, x: np.ndarray | None = None, samples: int | None = None) -> np.ndarray:
        """The state one control period after ``x`` (default: the state the plant holds) with the torque
        ``law(i, x_i)`` at sample ``i = 0 .. samples - 1`` (default: every internal step)."""
        ...


def _divisors(n: int) -> list[int]:
    return [d for d in range(1, n + 1) if n % d == 0]


def valid_rates(ts: float, steps: int) -> str:
    """The torque rates [Hz] whose period is a whole number of the plant's steps, as text."""
    return ", ".join(f"{d / ts:g}" for d in _divisors(steps)) + " Hz"


def torque_samples(rate: object, ts: float, steps: int, plant: str) -> int:
    """Torque samples per control period ``ts * rate`` for ``rate`` [Hz] on a plant of ``steps``
    internal steps per period of ``ts`` [s].

    Raises:
        InvalidParameter: a rate that is not a finite number > 0, or whose period is not a whole
            number of the plant's steps of ``ts / steps`` (the message names the step and lists the
            valid rates).
    """
    rate = positive_float(rate, "torque_rate")
    exact = ts * rate
    samples = int(round(exact))
    if samples < 1 or not math.isclose(samples, exact, rel_tol=1e-9) or steps % samples:
        raise InvalidParameter("torque_rate", rate,
                               f"a rate [Hz] whose period is a whole number of the {plant}'s steps of "
                               f"{1e3 * ts / steps:g} ms ({steps} per control period of {1e3 * ts:g} ms): "
                               f"one of {valid_rates(ts, steps)}")
    return samples


def steps_per_sample(samples: int | None, steps: int, plant: str) -> tuple[int, int]:
    """``(samples, internal steps per sample)``; ``samples=None`` samples at every internal step.

    Raises:
        InvalidParameter: ``samples`` not an integer >= 1 dividing ``steps``.
    """
    if samples is None:
        return steps, 1
    samples = check_count("samples", samples, 1)
    if steps % samples:
        raise InvalidParameter("samples", samples, f"a divisor of the {plant}'s {steps} steps per period: "
                                                   f"one of {_divisors(steps)}")
    return samples, steps // samples


def checked_torque(law: TorqueLaw, i: int, x: np.ndarray, nu: int) -> np.ndarray:
    """``law(i, x)`` as a float array (nu,).

    Raises:
        ShapeError: a torque of another size; NonFiniteError: a NaN or infinite torque.
    """
    u = np.asarray(law(i, x), dtype=float)
    if u.shape != (nu,):
        raise ShapeError(f"law({i}, x)", u.shape, f"({nu},) torques [N or N m]")
    if not np.isfinite(u).all():
        raise NonFiniteError(f"law({i}, x)")
    return u


def held_state(x: np.ndarray | None, held: np.ndarray, plant: str) -> np.ndarray:
    """The state a ``step_with`` starts from: ``x``, or the one the plant holds when ``x`` is ``None``.

    Raises:
        InvalidParameter: ``x`` is ``None`` and the plant holds no state yet.
    """
    if x is not None:
        return np.asarray(x, dtype=float)
    if not np.all(np.isfinite(held)):
        raise InvalidParameter("state", "unset", f"a state set by reset(x0) before step_with on the {plant}, "
                                                 "or step_with(law, x)")
    return held
