"""The contact schedule: which feet are on the ground at each time, fixed by a gait.

The schedule is the legged robot's hybrid structure. Unlike the biped's state-triggered guard it is
a function of time: a gait of period ``period`` [s] in which foot ``i`` is in the air over the phase
window ``[lift_i, lift_i + swing)`` (a fraction of the period). A horizon that starts at ``t0`` sees
the schedule shifted by ``t0``; a step whose contact set gains a foot begins with a touchdown
impulse.

* ``stand``: every foot down, always;
* ``trot``: diagonal pairs (front left + hind right, then front right + hind left) swing in turn,
  each for half a period, with a short all-feet stance (``double``) between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...exceptions import InvalidParameter

#: gaits by name
GAITS = ("stand", "trot")


@dataclass(frozen=True)
class Gait:
    """A periodic contact schedule for ``nfeet`` feet (order: FL, FR, HL, HR).

    Attributes:
        name: ``"stand"`` or ``"trot"``.
        period: gait period [s] (``inf`` for ``stand``).
        lift: phase (fraction of the period) at which each foot lifts (nfeet,).
        swing: fraction of the period each foot is in the air (0 for ``stand``).
        height: peak swing-foot height above the ground [m].
        start: time [s] at which the gait starts; before it, every foot is down.
    """

    name: str
    period: float
    lift: tuple[float, ...]
    swing: float
    height: float
    start: float = 0.0

    @property
    def nfeet(self) -> int:
        return len(self.lift)

    def phase(self, t: float) -> np.ndarray:
        """Each foot's swing phase at ``t`` (nfeet,): ``s`` in [0, 1) while in the air, ``-1`` on the ground."""
        return self.phases(np.array([float(t)]))[0]

    def phases(self, times: np.ndarray) -> np.ndarray:
        """:meth:`phase` at each of ``times`` (K,) [s] at once: (K, nfeet)."""
        times = np.asarray(times, dtype=float)
        out = np.full((times.shape[0], self.nfeet), -1.0)
        if self.swing <= 0.0:
            return out
        c = np.remainder((times - self.start) / self.period, 1.0)  # the gait cycle's fraction at each time
        s = np.remainder(c[:, None] - np.asarray(self.lift)[None, :], 1.0)
        air = (s < self.swing - 1e-12) & (times >= self.start)[:, None]
        out[air] = s[air] / self.swing
        return out

    def down(self, t: float) -> np.ndarray:
        """Which feet are on the ground at ``t`` (nfeet,) bool."""
        return self.phase(t) < 0.0

    def describe(self) -> dict:
        return {"gait": self.name, "period": self.period, "lift": list(self.lift), "swing": self.swing,
                "height": self.height, "start": self.start}


def make_gait(name: str, nfeet: int = 4, period: float = 0.5, double: float = 0.1, height: float = 0.05,
              start: float = 0.0) -> Gait:
    """A gait by name.

    Args:
        name: ``"stand"`` or ``"trot"``.
        nfeet: feet (4).
        period: trot period [s] (> 0).
        double: fraction of the period with all feet down, split between the two half-cycles, in [0, 0.5).
        height: swing apex [m] (> 0).
        start: trot from this time on [s].

    Raises:
        InvalidParameter: an unknown gait, or a value out of its range.
    """
    if name not in GAITS:
        raise InvalidParameter("gait", name, f"one of {list(GAITS)}")
    if nfeet != 4:
        raise InvalidParameter("nfeet", nfeet, "4 (the gaits here are a quadruped's)")
    if name == "stand":
        return Gait("stand", float("inf"), (0.0,) * 4, 0.0, 0.0, 0.0)
    if not (np.isfinite(period) and period > 0):
        raise InvalidParameter("period", period, "a positive gait period [s]")
    if not (0.0 <= double < 0.5):
        raise InvalidParameter("double", double, "a fraction in [0, 0.5)")
    if not (np.isfinite(height) and height > 0):
        raise InvalidParameter("height", height, "a positive swing height [m]")
    swing = 0.5 - double
    gap = double / 2
    # FL and HR lift at gap, FR and HL half a period later
    return Gait("trot", float(period), (gap, 0.5 + gap, 0.5 + gap, gap), swing, float(height), float(start))


def swing_progress(s: float) -> float:
    """Fraction of the way from lift-off to landing a swing foot has covered in the plane at phase
    ``s`` in [0, 1): ``(1 - cos pi s) / 2``, which leaves and arrives with zero velocity."""
    return 0.5 * (1.0 - np.cos(np.pi * s))


def swing_height(s: float, apex: float) -> float:
    """Target height of a swing foot at phase ``s`` in [0, 1) [m]: the bump
    ``apex (1 - cos 2 pi s) / 2``, which starts and ends at 0 with zero slope."""
    return apex * 0.5 * (1.0 - np.cos(2.0 * np.pi * s))


class HorizonSchedule:
    """The gait sampled on a horizon of ``N`` steps of ``dt`` from ``t0`` (set by :meth:`start`).

    Attributes:
        down: (N+1, nfeet) bool, feet on the ground during step ``k`` (row ``N``: at the horizon's end);
            keys: the same rows as tuples.
        touchdown: (N+1,) bool, step ``k`` begins with a touchdown impulse (a foot down at ``k`` that
            was up at ``k - 1``; never at ``k = 0``, where the plant's state is measured).
        phase: (N+1, nfeet) swing phases (``-1`` on the ground).
        t0: the horizon's start [s].
    """

    def __init__(self, gait: Gait, N: int, dt: float):
        self.gait, self.N, self.dt = gait, int(N), float(dt)
        self.start(0.0)

    def start(self, t0: float) -> None:
        """Sample the gait from ``t0`` [s] (the control step's time)."""
        self.t0 = float(t0)
        times = self.t0 + self.dt * np.arange(self.N + 1)
        self.phase = self.gait.phases(times)
        self.down = self.phase < 0.0
        self.touchdown = np.zeros(self.N + 1, dtype=bool)
        self.touchdown[1:] = np.any(self.down[1:] & ~self.down[:-1], axis=1)
        self._derive()

    def _derive(self) -> None:
        self.touchdown[:] = False
        self.touchdown[1:] = np.any(self.down[1:] & ~self.down[:-1], axis=1)
        #: each step's contact set as a tuple of bools (the contact modes' key)
        self.keys = [tuple(row) for row in self.down.tolist()]

    def land_early(self, foot: int) -> None:
        """Foot ``foot``, in the air in the gait, is already on the ground: hold it on the ground from
        now until its swing's end (no touchdown impulse: it is measured down at ``k = 0``)."""
        air = ~self.down[:, foot]
        rest = int(np.argmin(air)) if not air.all() else self.N + 1  # knots until the gait lands it
        self.down[:rest, foot] = True
        self.phase[:rest, foot] = -1.0
        self._derive()

    def land_late(self, foot: int, steps: int) -> None:
        """Foot ``foot``, due on the ground, is still in the air: keep it in the air for the first
        ``steps`` steps, at the end of its swing (phase just below 1), then land it (a touchdown)."""
        steps = int(min(max(steps, 0), self.N))
        down = self.down[:steps, foot]
        late = down.copy()
        self.down[:steps, foot] = False
        self.phase[:steps, foot] = np.where(late, 0.999, self.phase[:steps, foot])
        self._derive()
