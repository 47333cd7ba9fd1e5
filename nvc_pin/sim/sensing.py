"""What stands between the plant and the controller in :func:`~nvc_pin.sim.closed_loop.simulate`.

* :class:`MeasurementNoise`: the controller sees ``x_measured = x (+) n``, with
  ``n ~ N(0, diag(sigma^2))`` on the tangent space (size ``2 nv``, order ``(dq, dv)``) and
  ``(+)`` the robot's manifold integrate (:meth:`~nvc_pin.model.manifold.StateManifold.integrate`).
* :class:`ActuationDelay`: the control computed at step ``i`` is applied at step ``i + delay``.
"""

from __future__ import annotations

from collections import deque
from numbers import Integral

import numpy as np
import numpy.typing as npt

from ..exceptions import InvalidParameter
from ..model.manifold import StateManifold
from ..model.robot import Robot
from ..validation import as_vector, check_count


def check_noise(noise: npt.ArrayLike | None, robot: Robot) -> np.ndarray | None:
    """Standard deviations ``sigma`` (2 nv,) of the measurement noise, or ``None`` (no noise).

    Args:
        noise: ``None``, a scalar for every tangent coordinate, or ``2 nv`` values in the
            tangent order ``(dq (nv), dv (nv))`` [rad or m, rad/s or m/s].
        robot: the robot measured.

    Raises:
        ShapeError: not a scalar or ``2 nv`` values.
        NonFiniteError: a NaN or infinite entry.
        InvalidParameter: a negative standard deviation.
    """
    if noise is None:
        return None
    sigma = as_vector(noise, 2 * robot.nv, "noise (tangent-space standard deviations)")
    if np.any(sigma < 0):
        raise InvalidParameter("noise", sigma.tolist(), "standard deviations >= 0")
    return sigma


def check_seed(seed: object) -> int | tuple[int, ...]:
    """A noise seed: an int ``>= 0`` or a tuple of them (``numpy.random.SeedSequence`` entropy).

    Raises:
        InvalidParameter: anything else.
    """
    valid = "an integer >= 0 or a sequence of them"
    if isinstance(seed, bool):
        raise InvalidParameter("noise_seed", seed, valid)
    if isinstance(seed, Integral):
        if seed < 0:
            raise InvalidParameter("noise_seed", seed, valid)
        return int(seed)
    try:
        out = tuple(seed)  # type: ignore[call-overload]
    except TypeError:
        raise InvalidParameter("noise_seed", seed, valid) from None
    if not out or not all(isinstance(s, Integral) and not isinstance(s, bool) and s >= 0 for s in out):
        raise InvalidParameter("noise_seed", seed, valid)
    return tuple(int(s) for s in out)


def check_delay(delay: object) -> int:
    """An actuation delay: a whole number of control periods ``>= 0``.

    Raises:
        InvalidParameter: a negative or non-integer delay.
    """
    if isinstance(delay, bool):
        raise InvalidParameter("delay", delay, "an integer >= 0 (control periods)")
    return check_count("delay", delay, 0)


class MeasurementNoise:
    """Gaussian noise on the tangent space of the state: ``x_measured = x (+) sigma * w``, ``w ~ N(0, I)``.

    Args:
        robot: the robot measured.
        sigma: standard deviations (2 nv,) (see :func:`check_noise`).
        seed: seed of the ``numpy.random.Generator`` (see :func:`check_seed`): the same seed
            draws the same noise.
    """

    def __init__(self, robot: Robot, sigma: np.ndarray, seed: int | tuple[int, ...] = 0):
        self.sigma = np.asarray(sigma, dtype=float)
        self.seed = seed
        self._manifold = StateManifold(robot)
        self._rng = np.random.default_rng(seed)
        #: the stream of the measurements between updates (a child of the seed's): the updates' own
        #: measurements stay those of a run without them
        self._between = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])

    def measure(self, x: np.ndarray) -> np.ndarray:
        """One measurement (nq+nv,) of the true state ``x`` (one draw of ``2 nv`` normals)."""
        return self._manifold.integrate(x, self.sigma * self._rng.standard_normal(self.sigma.size))

    def measure_between(self, x: np.ndarray) -> np.ndarray:
        """A measurement (nq+nv,) of ``x`` at a torque sample between two control updates, with the same
        noise from a second stream (:meth:`measure`'s draws are left as they are)."""
        return self._manifold.integrate(x, self.sigma * self._between.standard_normal(self.sigma.size))


class ActuationDelay:
    """A first-in first-out line of ``delay`` controls: :meth:`push` returns what is applied now.

    Before the first computed control arrives (the first ``delay`` steps) the actuator applies
    ``idle``: the control nearest zero within the robot's limits (zero when the box holds it).

    Args:
        delay: control periods between computing a control and applying it (``>= 1``).
        idle: the control (nu,) applied while the line fills.
    """

    def __init__(self, delay: int, idle: np.ndarray):
        self.delay = int(delay)
        self._line: deque[np.ndarray] = deque(np.array(idle, dtype=float) for _ in range(self.delay))

    def push(self, u: np.ndarray) -> np.ndarray:
        """Queue ``u`` (computed now) and return the control computed ``delay`` steps ago."""
        self._line.append(np.array(u, dtype=float))
        return self._line.popleft()


def sensing_record(noise: npt.ArrayLike | None, noise_seed: int | tuple[int, ...], delay: int) -> dict:
    """``{"noise": [...] or a number or None, "noise_seed": int or [...], "delay": int}``, JSON-ready."""
    if noise is not None:
        noise = float(noise) if np.ndim(noise) == 0 else [float(s) for s in np.ravel(noise)]  # type: ignore[arg-type]
    seed = int(noise_seed) if isinstance(noise_seed, Integral) else [int(s) for s in noise_seed]
    return {"noise": noise, "noise_seed": seed, "delay": int(delay)}
