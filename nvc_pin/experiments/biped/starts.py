"""Gait initiation from perturbed standing starts: the fraction of random starts that walk.

A start (:class:`StandingStarts`) is the robot standing on its stance foot, toe at the origin,
released at rest up to small errors:

* hip height ``h ~ U(hip_height)`` [m]: the stance leg leans forward by ``arccos(h)`` (a rigid
  leg on a toe on the ground: the hip height *is* the stance leg's lean), then the stance
  angle gets ``N(0, angle_sigma)`` on top;
* swing leg ``theta_m = -theta_s + N(0, angle_sigma)`` (legs together, ours: ``q2 = q1 + ...``)
  and torso ``theta_t ~ N(0, angle_sigma)`` [rad];
* the swing leg's and the torso's rates ``~ N(0, rate_sigma)``, the stance leg's
  ``~ N(0, stance_rate_sigma)`` [rad/s] (default the same); the hip's velocity follows from
  the stance leg's rate (the toe is still: ``0.1 rad/s`` is the hip moving at ``0.1 m/s``).

Trial ``i`` of seed ``s`` draws from ``numpy.random.default_rng([s, i])``. Each start walks
``duration`` [s] under :func:`~nvc_pin.experiments.biped.walk.run_biped` with the given
:class:`~nvc_pin.experiments.biped.walk.BipedParams`; trials run through
:func:`~nvc_pin.experiments.parallel.parallel_map`. Besides the start, each record holds its
capture coordinate ``xi = theta_s + thetadot_s / sqrt(g / l)`` [rad] (``l = 1 m``): for a
point-foot biped without ankle torque a start with ``xi < 0`` falls backward unless the torso
and the swing leg can move the centre of mass ahead of the toe in time, or it steps backward
(the default here: ``backward_steps=True``, the guard counts a backward step); a forward-only
touchdown guard cannot catch it that way.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from functools import partial

import numpy as np

from ...exceptions import InvalidParameter
from ...systems.biped import model as biped
from ..common import write_json
from ..parallel import parallel_map

G_OVER_L = 9.81  # [1/s^2] of a 1 m leg


@dataclass(frozen=True)
class StandingStarts:
    """The distribution of standing starts (see the module notes).

    Attributes:
        hip_height: ``(low, high)`` [m], ``0 < low <= high <= 1``.
        angle_sigma: standard deviation of the joint angle errors [rad].
        rate_sigma: standard deviation of the swing leg's and the torso's rates [rad/s].
        stance_rate_sigma: standard deviation of the stance leg's rate [rad/s]; ``None``: ``rate_sigma``.
    """

    hip_height: tuple[float, float] = (0.995, 1.0)
    angle_sigma: float = 0.05
    rate_sigma: float = 0.2
    stance_rate_sigma: float | None = None

    def __post_init__(self) -> None:
        lo, hi = self.hip_height
        if not (0.0 < lo <= hi <= 1.0):
            raise InvalidParameter("hip_height", self.hip_height, "(low, high) with 0 < low <= high <= 1 [m]")
        for name in ("angle_sigma", "rate_sigma", "stance_rate_sigma"):
            value = getattr(self, name)
            if name == "stance_rate_sigma" and value is None:
                continue
            if not (np.isfinite(value) and value >= 0):
                raise InvalidParameter(name, value, "a standard deviation >= 0")

    def sample(self, seed: int, index: int = 0) -> np.ndarray:
        """Start ``index`` of ``seed``: our state (10,)."""
        rng = np.random.default_rng([int(seed), int(index)])
        lean = float(np.arccos(rng.uniform(*self.hip_height)))
        da = rng.normal(0.0, self.angle_sigma, 3)
        w = rng.normal(0.0, 1.0, 3) * [self.rate_sigma if self.stance_rate_sigma is None else self.stance_rate_sigma,
                                        self.rate_sigma, self.rate_sigma]
        q1 = lean + da[0]
        x = np.zeros(10)
        x[2:5] = q1, q1 + da[1], da[2]
        x[0], x[1] = np.sin(q1), np.cos(q1)  # stance toe at the origin
        x[7:10] = w
        x[5], x[6] = np.cos(q1) * w[0], -np.sin(q1) * w[0]
        return x


def capture_coordinate(x: np.ndarray) -> float:
    """``xi = theta_s + thetadot_s / sqrt(g / l)`` [rad] of our state ``x`` (see the module notes)."""
    P = biped.to_paper(x)
    return float(P[0] + P[5] / np.sqrt(G_OVER_L))


def _trial(item, params, duration):
    index, x0 = item
    from .walk import run_biped

    t0 = time.perf_counter()
    _, s = run_biped(duration, params=params, x0=x0, progress=False)
    P = biped.to_paper(x0)
    return {
        "index": int(index),
        "walked": not s["fell"],
        "status": s["status"],
        "steps": s["steps"],
        "distance_m": s["distance"],
        "duration_s": s["duration"],
        "start_paper": P.tolist(),
        "hip_height_m": float(x0[1]),
        "xi_rad": capture_coordinate(x0),
        "startup": s["startup"],
        "wall_s": time.perf_counter() - t0,
    }


def biped_starts(trials: int = 20, seed: int = 0, duration: float = 30.0, params=None,
                 starts: StandingStarts | None = None, jobs: int = 1, json_path: str | None = None,
                 plot_path: str | None = None, progress: bool = True) -> dict:
    """How many of ``trials`` random standing starts walk ``duration`` [s] without a fall.

    Args:
        trials: number of starts; seed: their seed (trial ``i`` uses ``[seed, i]``).
        duration: simulated time of each walk [s].
        params: :class:`~nvc_pin.experiments.biped.walk.BipedParams` (default: Table II with the
            predicted start-up kick, ``startup="predict"``, and backward steps,
            ``backward_steps=True``).
        starts: the distribution (default :class:`StandingStarts`).
        jobs: parallel workers (:func:`~nvc_pin.experiments.parallel.parallel_map`).
        json_path, plot_path: where to write the result and its figure.

    Returns:
        JSON-ready: ``walked``, ``trials``, ``fraction``, the distribution, the params and one
        record per start.
    """
    from .walk import BipedParams

    if int(trials) != trials or trials < 1:
        raise InvalidParameter("trials", trials, "an integer >= 1")
    params = params or BipedParams(startup="predict", backward_steps=True)
    starts = starts or StandingStarts()
    items = [(i, starts.sample(seed, i)) for i in range(int(trials))]
    t0 = time.perf_counter()
    runs = parallel_map(partial(_trial, params=params, duration=float(duration)), items, jobs=jobs,
                        desc="biped-starts", progress=progress)
    walked = sum(r["walked"] for r in runs)
    out = {
        "walked": int(walked),
        "trials": int(trials),
        "fraction": walked / trials,
        "seed": int(seed),
        "duration_s": float(duration),
        "distribution": {**asdict(starts), "hip_height": list(starts.hip_height),
                         "swing_leg": "legs together + N(0, angle_sigma)", "torso": "N(0, angle_sigma)",
                         "rates": "swing leg and torso N(0, rate_sigma), stance leg N(0, stance_rate_sigma)"},
        "params": params.record(),
        "runs": runs,
        "failed_xi_rad": sorted(r["xi_rad"] for r in runs if not r["walked"]),
        "wall_time_s": time.perf_counter() - t0,
    }
    if plot_path:
        out["plot"] = plot_starts(out, plot_path)
    write_json(json_path, out)
    return out


def plot_starts(result: dict, path: str) -> str:
    """Each start's stance angle and rate (left) and swing / torso angles (right), walked or fell."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    runs = result["runs"]
    P = np.array([r["start_paper"] for r in runs])
    ok = np.array([r["walked"] for r in runs])
    fig = Figure(figsize=(9.0, 4.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for mask, style, label in ((ok, dict(marker="o", color="tab:green"), "walked"),
                               (~ok, dict(marker="x", color="tab:red"), "fell")):
        ax1.scatter(P[mask, 0], P[mask, 5], label=label, **style)
        ax2.scatter(P[mask, 1], P[mask, 2], label=label, **style)
    lim = np.array(ax1.get_xlim())
    ax1.plot(lim, -np.sqrt(G_OVER_L) * lim, "k--", lw=0.8, label="xi = 0")
    ax1.set_xlim(lim)
    ax1.set_xlabel("theta_s [rad] (lean over the stance toe)")
    ax1.set_ylabel("thetadot_s [rad/s]")
    ax2.set_xlabel("theta_m [rad] (swing leg)")
    ax2.set_ylabel("theta_t [rad] (torso)")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"standing starts: {result['walked']} of {result['trials']} walk {result['duration_s']:g} s "
                 f"(seed {result['seed']})")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


__all__ = ["StandingStarts", "biped_starts", "capture_coordinate", "plot_starts"]
