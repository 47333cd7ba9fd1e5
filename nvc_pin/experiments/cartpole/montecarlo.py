"""Fig. 4b: Monte Carlo over the initial angle theta0 ~ U[0, 2 pi) at Table II parameters."""

from __future__ import annotations

import json
import os
from functools import partial

import numpy as np

from ...sim.plants import PlantSpec
from ...systems.cartpole import CartPoleParams
from ..common import new_figure, plant_record, run_cartpole, save_figure, write_json
from ..parallel import parallel_map


def trial_angle(seed: int, index: int) -> float:
    """The initial angle of trial ``index`` [rad]: drawn from its own stream ``(seed, index)``."""
    return float(np.random.default_rng([int(seed), int(index)]).uniform(0.0, 2.0 * np.pi))


def _trial(item, params: CartPoleParams, duration: float, overrides: dict | None = None,
           plant: PlantSpec | None = None) -> dict:
    name, index, theta0 = item
    spec = plant or PlantSpec()
    if spec.noise is not None:
        spec = spec.for_trial(index)
    out = run_cartpole(name, theta0, duration, params, overrides=overrides, plant=spec)
    out["trial"] = index
    if spec.noise is not None:
        out["noise_seed"] = list(spec.noise_seed)
    return out


def partial_log(json_path: str | None):
    """``on_result`` that appends each finished trial to ``<json_path>.partial.jsonl`` (none without a
    path): what a long run has finished if it stops; :func:`drop_partial_log` removes it once the whole
    JSON is written."""
    if not json_path:
        return None
    path = json_path + ".partial.jsonl"
    open(path, "w").close()

    def log(i, r):
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(r, default=float) + "\n")

    return log


def drop_partial_log(json_path: str | None) -> None:
    """Remove the :func:`partial_log` of ``json_path`` (the whole JSON is written)."""
    if json_path and os.path.exists(json_path + ".partial.jsonl"):
        os.remove(json_path + ".partial.jsonl")


def summarize(results: list[dict]) -> dict:
    """Success count and convergence-time range of each controller."""
    table = {}
    for name in dict.fromkeys(r["controller"] for r in results):
        rs = [r for r in results if r["controller"] == name]
        times = [r["converged_at"] for r in rs if r["success"]]
        table[name] = {
            "trials": len(rs), "successes": len(times),
            "converged_min": min(times) if times else None, "converged_max": max(times) if times else None,
            "converged_median": float(np.median(times)) if times else None,
            "compute_ms_median": float(np.median([r["compute_ms_median"] for r in rs])),
        }
    return table


def montecarlo(controllers=("nvc",), trials: int = 50, seed: int = 0, duration: float = 15.0, jobs: int = 1,
               backend: str = "joblib", scheduler: str | None = None, json_path: str | None = None,
               plot_path: str | None = None, params: CartPoleParams | None = None, progress: bool = True,
               overrides: dict | None = None, plant: PlantSpec | None = None) -> dict:
    """Run ``trials`` inversions per controller from ``theta0 ~ U[0, 2 pi)``; ``overrides``: constructor
    arguments of the controllers beyond Table II (e.g. ``{"gamma": 1.0}``).

    ``plant`` (default RK4, 5 substeps): trial ``i`` draws its noise from the seed
    ``(plant.noise_seed, i)`` (:meth:`~nvc_pin.sim.plants.PlantSpec.for_trial`), recorded in the
    trial: independent streams across trials, the same stream for every controller on trial ``i``.

    Returns:
        ``{"summary": {controller: {...}}, "trials": [...], "plant": {...}, ...}`` (also written to ``json_path``).
    """
    p = params or CartPoleParams()
    record = plant_record(plant, p)
    items = [(name, i, trial_angle(seed, i)) for name in controllers for i in range(int(trials))]
    log = partial_log(json_path)
    trial = partial(_trial, params=p, duration=float(duration), overrides=overrides, plant=plant)
    results = parallel_map(trial, items, jobs=jobs, backend=backend, scheduler=scheduler, desc="montecarlo",
                           progress=progress, on_result=log)
    data = {
        "experiment": "montecarlo", "system": "cartpole", "seed": int(seed), "trials_per_controller": int(trials),
        "duration": float(duration), "params": p.as_dict(), "plant": record, "overrides": overrides or {},
        "summary": summarize(results), "trials": results,
        "paper": {"nvc": {"successes": "50/50", "converged": [4.7, 10.1]}, "sac": {"successes": "0/50"}},
    }
    write_json(json_path, data)
    drop_partial_log(json_path)
    if plot_path:
        plot_montecarlo(data, plot_path)
    return data


def plot_montecarlo(data: dict, path: str) -> None:
    """Convergence time against theta0 per controller; failures at the top edge."""
    fig, ax = new_figure(1, 1, size=(7.0, 4.0))
    ax = ax[0, 0]
    dur = data["duration"]
    for j, (name, s) in enumerate(data["summary"].items()):
        rs = [r for r in data["trials"] if r["controller"] == name]
        ok = [r for r in rs if r["success"]]
        bad = [r for r in rs if not r["success"]]
        line = ax.plot([r["theta0"] for r in ok], [r["converged_at"] for r in ok], "o", ms=4,
                       label=f"{name}: {s['successes']}/{s['trials']} inverted")[0]
        ax.plot([r["theta0"] for r in bad], [dur * (1.02 + 0.02 * j)] * len(bad), "x", color=line.get_color())
    ax.axhline(dur, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("initial angle theta0 [rad] (0 = upright)")
    ax.set_ylabel("convergence time [s] (x: not inverted)")
    ax.set_xlim(0, 2 * np.pi)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Monte Carlo, seed {data['seed']}, {data['duration']:g} s runs", fontsize=9)
    save_figure(fig, path)
