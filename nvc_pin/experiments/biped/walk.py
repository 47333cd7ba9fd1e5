"""Closed-loop walks of the three-link biped (Section V-B, Figs. 6-7).

* :class:`~nvc_pin.experiments.biped.params.BipedParams`: Table II (``T = 1.0 s``, ``ts = 0.01 s``,
  ``Q``, ``x_d``, ``|u| <= 30``, ``gamma = 0.1``, ``R = 0.1``, ``k = 0.5``) and the plant's settings.
* :class:`~nvc_pin.experiments.biped.loop.BipedLoop`: controller + plant, run by
  :func:`~nvc_pin.sim.closed_loop.simulate` (the push map replays from a snapshot).
* :func:`run_biped`: walk from standing at rest, optional torso angular-velocity kicks (Fig. 7),
  a summary and a phase plot (Fig. 6b); the walk is a :class:`~nvc_pin.sim.result.SimulationResult`.

The controller's model is the hybrid semi-implicit Euler map at ``ts`` (exact Jacobians through
impacts). The plant (``BipedParams.plant``) is either the same hybrid system integrated with RK4
on ``plant_substeps`` substeps per period (``"hybrid"``, events located inside each substep), or
MuJoCo on the biped's URDF with soft point-foot contacts (``"mujoco"``,
:class:`~nvc_pin.sim.plants.mujoco_biped.MujocoBipedPlant`); ``torso_mass_scale`` changes the
plant's torso, never the controller's model. A fall is
:func:`~nvc_pin.systems.biped.startup.fall_reason`: the hip below 0.7 m or ``|theta_t|`` above 60 degrees.
The push map and the standing-start experiment live in :mod:`nvc_pin.experiments.biped.pushes`
and :mod:`nvc_pin.experiments.biped.starts`.
"""

from __future__ import annotations

import itertools
import json
import os

import numpy as np

from ...sim.result import SimulationResult
from ...sim.statistics import time_stats_ms
from ...systems.biped import model as biped
from ...systems.biped.startup import FALL_HIP_HEIGHT, FALL_TORSO_ANGLE
from .loop import BipedLoop, StartingController, torso_push
from .params import PLANTS, BipedParams

__all__ = ["FALL_HIP_HEIGHT", "FALL_TORSO_ANGLE", "PLANTS", "BipedLoop", "BipedParams", "StartingController",
           "impacts", "plot_phases", "run_biped", "summarize", "torso_push"]


def torso_kicks(kick: float, every: float):
    """The disturbance of Fig. 7: the torso's angular velocity jumps by ``kick`` [rad/s] at
    ``every, 2 every, ...`` [s] (for :func:`~nvc_pin.sim.closed_loop.simulate`)."""
    schedule = {"next": every}

    def disturb(t: float, x: np.ndarray) -> np.ndarray:
        if t + 1e-9 >= schedule["next"]:
            x = x.copy()
            x[9] += kick
            schedule["next"] += every
        return x

    return disturb


def run_biped(
    duration: float,
    torso_kick: float | None = None,
    every: float | None = None,
    params: BipedParams | None = None,
    x0: np.ndarray | None = None,
    progress: bool = True,
    out_prefix: str | None = None,
    torque_rate: float | None = None,
) -> tuple[SimulationResult, dict]:
    """Walk from standing at rest for ``duration`` [s]; the first fall ends the walk.

    Args:
        duration: simulated time [s].
        torso_kick: torso angular-velocity jump [rad/s] (paper Fig. 7: -0.15), applied at
            ``every, 2 every, ...`` [s].
        params: controller/plant settings.
        x0: initial state (ours); default :func:`nvc_pin.systems.biped.model.standing_state`.
        progress: a progress bar.
        out_prefix: if given, write ``<prefix>.json`` (summary) and ``<prefix>_phase.png``.
        torque_rate: the controller's law between updates at this rate [Hz] (``simulate``'s); default
            a zero-order hold.

    Returns:
        ``(run, summary)``; see :func:`summarize` for the summary's keys.
    """
    loop = BipedLoop(params)
    x = biped.standing_state() if x0 is None else np.asarray(x0, float).copy()
    kicks = torso_kicks(torso_kick, every) if (torso_kick and every) else None
    rate = {} if torque_rate is None else {"torque_rate": torque_rate}
    run = loop.run(x, duration, disturbance=kicks, progress=progress, **rate)
    run.plant = loop.plant_record()
    summary = summarize(run, loop)
    if out_prefix:
        summary["phase_plot"] = plot_phases(run, f"{out_prefix}_phase.png")
        with open(f"{out_prefix}.json", "w", encoding="utf-8") as fh:
            json.dump(summary, fh, indent=2)
    return run, summary


def impacts(run: SimulationResult, loop: BipedLoop) -> list[tuple[float, float]]:
    """``(t [s], stance toe x [m] after the impact)`` per touchdown of the walk."""
    return [(t, loop.stance_toe_x(run.states[i + 1])) for t, i in run.events]


def _stats(a) -> dict:
    a = np.asarray(a, float)
    if a.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
        "n": int(a.size),
    }


def _window_speeds(t: np.ndarray, x: np.ndarray, window: float) -> dict:
    """Mean hip speed [m/s] over consecutive windows of ``window`` [s] (steady progress)."""
    n = int(t[-1] // window) if t.size else 0
    if n == 0:
        return {"window_s": window, "min": float("nan"), "max": float("nan"), "speeds": []}
    idx = [int(np.searchsorted(t, j * window - 1e-9)) for j in range(n + 1)]
    v = [float((x[b] - x[a]) / window) for a, b in itertools.pairwise(idx)]
    return {"window_s": window, "min": min(v), "max": max(v), "speeds": v}


def summarize(run: SimulationResult, loop: BipedLoop) -> dict:
    """JSON-ready figures of a walk of ``loop``.

    ``steps`` counts touchdowns; step length = advance of the stance toe [m] and step time =
    time between touchdowns [s], both over every step after the first (gait initiation).
    ``mean_speed`` = hip distance / duration [m/s]; ``steady_speed`` over the second half.
    The timings are :func:`_timing`'s, the contact statistics :func:`_contact`'s.
    """
    p = loop.params
    duration = float(run.times[-1])
    imps = impacts(run, loop)
    t_imp = np.array([t for t, _ in imps])
    x_toe = np.array([0.0] + [xt for _, xt in imps])
    step_times = np.diff(t_imp)
    half = len(run.times) // 2
    t_half = run.times[-1] - run.times[half]
    X = run.states
    return {
        "status": run.status_text,
        "fell": run.diverged,
        "duration": duration,
        "params": {**p.record(), "stance": loop.stance},
        "plant": run.plant,
        "startup": loop.startup.record() if loop.startup is not None else None,
        "steps": len(imps),
        "distance": float(X[-1, 0] - X[0, 0]),
        "mean_speed": float((X[-1, 0] - X[0, 0]) / duration) if duration > 0 else 0.0,
        "steady_speed": float((X[-1, 0] - X[half, 0]) / t_half) if t_half > 0 else 0.0,
        "step_length": _stats(np.diff(x_toe)[1:]),
        "step_time": _stats(step_times[1:] if step_times.size > 1 else []),
        "first_touchdown_time": float(t_imp[0]) if t_imp.size else None,
        **_timing(run, duration),
        "speed_per_window": _window_speeds(run.times, X[:, 0], 30.0),
        "min_hip_height": float(X[:, 1].min()),
        "max_abs_torso_deg": float(np.degrees(np.abs(X[:, 4]).max())),
        "contact": _contact(run.contact_forces),
        "kicks": len(run.disturbance_times),
        "saturated_fraction": float(np.mean(np.abs(run.controls) >= p.u_max - 1e-9)) if run.controls.size else 0.0,
    }


def _timing(run: SimulationResult, duration: float) -> dict:
    """``compute_ms_per_step`` / ``realtime_factor``: wall time of the controller update (they
    include time the OS gave to other processes); ``cpu_ms_per_step`` / ``realtime_factor_cpu``:
    this process's CPU time, the better figure on a shared machine; ``realtime_factor_with_plant``
    / ``realtime_factor_cpu_with_plant``: the whole closed loop (controller + plant +
    bookkeeping) in wall and CPU time; ``plant_ms_per_step`` / ``loop_ms_per_step``: the plant's
    and the whole period's wall time per control step."""
    total_compute = float(run.compute_times.sum())
    cpu = run.cpu_times
    return {
        "compute_ms_per_step": time_stats_ms(run.compute_times),
        "realtime_factor": float(duration / total_compute) if total_compute > 0 else float("inf"),
        "cpu_ms_per_step": time_stats_ms(cpu) if cpu is not None and cpu.size else None,
        "realtime_factor_cpu": float(duration / cpu.sum()) if cpu is not None and cpu.sum() > 0 else None,
        "realtime_factor_with_plant": float(duration / run.wall_time) if run.wall_time > 0 else float("inf"),
        "realtime_factor_cpu_with_plant": float(duration / run.cpu_time) if run.cpu_time > 0 else None,
        "plant_ms_per_step": time_stats_ms(run.plant_times) if run.plant_times.size else None,
        "loop_ms_per_step": time_stats_ms(run.loop_times) if run.loop_times.size else None,
    }


def _contact(forces: np.ndarray) -> dict:
    """Statistics of the stance force (K, 3) [N] the plant reported in each control period: the
    normal force, the fraction of periods it pulled, the friction ratio ``|f_x| / f_z``."""
    fz, fx = forces[:, 2], forces[:, 0]
    pos = fz > 1e-9
    return {
        "normal_force_N": _stats(fz),
        "fraction_normal_negative": float(np.mean(fz < 0.0)) if fz.size else float("nan"),
        "max_friction_ratio": float(np.max(np.abs(fx[pos]) / fz[pos])) if pos.any() else float("nan"),
        "p99_friction_ratio": float(np.percentile(np.abs(fx[pos]) / fz[pos], 99)) if pos.any() else float("nan"),
    }


def plot_phases(run: SimulationResult, path: str) -> list[str]:
    """Fig. 6b: phase portraits of ``theta_s``, ``theta_m``, ``theta_t`` for the first 5 s
    (gait initiation) and from 10 s to the end; writes ``<path>`` and ``<path>`` with
    ``_steady`` before the extension. Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    from ...viz.plots import plot_phase

    P = biped.to_paper(run.states)
    t = run.times
    labels = ["theta_s (stance leg)", "theta_m (swing leg)", "theta_t (torso)"]
    out = []
    first = t <= 5.0
    out.append(plot_phase(t[first], P[first, :3], P[first, 5:8], labels, path, title="gait initiation, 0-5 s"))
    late = t >= 10.0
    if late.sum() > 2:
        root, ext = os.path.splitext(path)
        out.append(
            plot_phase(t[late], P[late, :3], P[late, 5:8], labels, f"{root}_steady{ext}", title=f"10 s - {t[-1]:.0f} s")
        )
    return out
