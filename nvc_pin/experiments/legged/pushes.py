"""Pushes on a legged robot's base: random ones during a run, and the push map (the legged Fig. 8).

A push is a horizontal force on the base for ``duration`` (0.1 s). :func:`random_pushes` draws
``count`` of them at random times and directions, at least ``gap`` seconds apart.
:func:`push_map` finds, per direction, the largest tolerated magnitude: the robot stands ``settle``
seconds, is pushed, and must not fall in the ``recover`` seconds after; the magnitude doubles from
``start`` until a fall, then is bisected to ``resolution``. Magnitudes are in units of the robot's
weight ``m g``.
"""

from __future__ import annotations

import numpy as np

from ...exceptions import InvalidParameter
from ...systems.legged.run import Push, run_legged
from .setup import legged_setup


def random_pushes(duration: float, count: int, force: float, rng: np.random.Generator, *, first: float = 2.0,
                  gap: float = 3.0, push: float = 0.1) -> list[Push]:
    """``count`` pushes of ``force`` [N] in random horizontal directions at random times in
    ``[first, duration - gap]``, at least ``gap`` apart.

    Raises:
        InvalidParameter: the pushes do not fit in the run.
    """
    span = duration - gap - first - (count - 1) * gap
    if count < 0 or (count > 0 and span < 0):
        raise InvalidParameter("pushes", count, f"at most {int((duration - first) // gap)} pushes {gap} s apart in "
                               f"{duration} s")
    slack = np.sort(rng.uniform(0.0, max(span, 0.0), count))
    times = first + slack + gap * np.arange(count)
    angles = rng.uniform(0.0, 2 * np.pi, count)
    return [Push(float(t), (force * float(np.cos(a)), force * float(np.sin(a)), 0.0), push)
            for t, a in zip(times, angles)]


def push_trial(name: str, plant: str, angle: float, magnitude: float, *, settle: float = 1.0, recover: float = 2.0,
               push: float = 0.1, base_mass: float = 1.0) -> bool:
    """Whether the robot standing ``settle`` s survives a push of ``magnitude`` m g at ``angle`` [rad]."""
    s = legged_setup(name, "stand", plant, base_mass=base_mass)
    f = magnitude * s.legged.weight
    p = Push(settle, (f * float(np.cos(angle)), f * float(np.sin(angle)), 0.0), push)
    run = run_legged(s.legged, s.controller, s.plant, settle + push + recover, pushes=[p])
    return not run.fell


def _largest(name, plant, angle, start, resolution, limit, **kw) -> float:
    lo, hi = 0.0, start
    while hi <= limit and push_trial(name, plant, angle, hi, **kw):
        lo, hi = hi, 2 * hi
    if hi > limit:
        return lo
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if push_trial(name, plant, angle, mid, **kw):
            lo = mid
        else:
            hi = mid
    return lo


def push_map(name: str, plant: str = "mujoco", directions: int = 8, *, start: float = 0.25,
             resolution: float = 0.05, limit: float = 8.0, jobs: int = 2, **kw) -> list[dict]:
    """Per direction (``directions`` evenly spaced, 0 = forward, counter-clockwise), the largest
    tolerated push in m g and in N: ``[{"angle_deg", "largest_mg", "largest_N"}]``.

    Raises:
        InvalidParameter: a bad count or range.
    """
    if directions < 1 or not (0 < resolution < start <= limit):
        raise InvalidParameter("push map", (directions, start, resolution, limit),
                               "directions >= 1 and 0 < resolution < start <= limit")
    from joblib import Parallel, delayed

    angles = [2 * np.pi * i / directions for i in range(directions)]
    found = Parallel(n_jobs=jobs)(delayed(_largest)(name, plant, a, start, resolution, limit, **kw) for a in angles)
    weight = legged_setup(name, "stand", plant).legged.weight
    return [{"angle_deg": round(float(np.degrees(a)), 1), "largest_mg": float(m), "largest_N": float(m * weight)}
            for a, m in zip(angles, found)]
