"""Figs. 3 and 4a of the paper on the cart-pole, as a PNG and a JSON each."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np

from ...sim.plants import PlantSpec
from ...systems.cartpole import CartPoleParams
from ..common import new_figure, plant_record, run_cartpole, save_figure, write_json
from ..parallel import parallel_map


def _run(item, duration: float, keep: bool = True, plant: PlantSpec | None = None) -> dict:
    name, params, theta0, dur = item
    return run_cartpole(name, theta0, dur if dur is not None else duration, params, keep_trajectory=keep, plant=plant)


def _strip(r: dict) -> dict:
    return {k: v for k, v in r.items() if k not in ("times", "theta", "x_c", "u", "cost")}


def fig3(duration: float = 15.0, u_max: float = 5.0, limits=(1.0, 2.0, 3.0, 4.0), limit_duration: float = 30.0,
         json_path: str | None = None, plot_path: str | None = None, jobs: int = 1, progress: bool = True,
         params: CartPoleParams | None = None, plant: PlantSpec | None = None) -> dict:
    """NVC and SAC at ``u_max`` from theta0 = pi (theta(t), u(t)); and the smallest of ``limits`` at which
    NVC inverts within ``limit_duration`` seconds (the paper: 1 N "given the time"). ``params``:
    Table II and the NVC settings (default :class:`CartPoleParams`; its ``u_max`` is replaced);
    ``plant``: every run's plant, noise and delay (default RK4, 5 substeps; the same noise for each run)."""
    p0 = params or CartPoleParams()
    base = replace(p0, u_max=float(u_max))
    record = plant_record(plant, base)
    items = [("nvc", base, np.pi, duration), ("sac", base, np.pi, duration)]
    items += [("nvc", replace(p0, u_max=float(f)), np.pi, limit_duration) for f in limits]
    res = parallel_map(partial(_run, duration=duration, plant=plant), items, jobs=jobs, desc="fig3", progress=progress)
    runs, search = res[:2], res[2:]
    inverted = [(f, r) for f, r in zip(limits, search, strict=True) if r["success"]]
    smallest = min(inverted, key=lambda fr: fr[0]) if inverted else None
    summary = {
        "u_max": u_max,
        "nvc": {"success": runs[0]["success"], "converged_at": runs[0]["converged_at"]},
        "sac": {"success": runs[1]["success"], "converged_at": runs[1]["converged_at"]},
        "limit_search": [{"u_max": f, "success": r["success"], "converged_at": r["converged_at"]}
                         for f, r in zip(limits, search, strict=True)],
        "smallest_limit": None if smallest is None else {"u_max": smallest[0], "converged_at": smallest[1]["converged_at"]},
        "limit_duration": limit_duration,
        "paper": {"nvc_5N": "inverts", "sac_5N": "needs >= 15 N [9]", "smallest_limit": "1 N given the time"},
    }
    data = {"experiment": "fig3", "params": base.as_dict(), "plant": record, "summary": summary, "runs": runs,
            "limit_runs": search}
    write_json(json_path, data)
    if plot_path:
        plot_fig3(data, plot_path)
    return data


def fig4a(duration: float = 15.0, controllers=("nvc", "sac", "ilqr", "ilqr-unlimited"), json_path: str | None = None,
          plot_path: str | None = None, jobs: int = 1, progress: bool = True,
          params: CartPoleParams | None = None, plant: PlantSpec | None = None) -> dict:
    """NVC, SAC, iLQR-limited and iLQR-unlimited from theta0 = pi at Table II: cost and theta over time,
    on ``plant`` (default RK4, 5 substeps; the same noise for each controller)."""
    p = params or CartPoleParams()
    record = plant_record(plant, p)
    items = [(c, p, np.pi, duration) for c in controllers]
    runs = parallel_map(partial(_run, duration=duration, plant=plant), items, jobs=jobs, desc="fig4a",
                        progress=progress)
    summary = {r["controller"]: {**{k: r[k] for k in ("success", "converged_at", "final_cost", "compute_ms_median")}}
               for r in runs}
    data = {"experiment": "fig4a", "params": p.as_dict(), "plant": record, "summary": summary, "runs": runs}
    write_json(json_path, data)
    if plot_path:
        plot_fig4a(data, plot_path)
    return data


def plot_fig3(data: dict, plot_path: str) -> None:
    """theta(t) and u(t) of NVC and SAC; |theta|(t) of the limit search."""
    runs, search = data["runs"], data["limit_runs"]
    u_max = data["summary"]["u_max"]
    limits = [s["u_max"] for s in data["summary"]["limit_search"]]
    fig, ax = new_figure(3, 1, size=(8.0, 7.5))
    for r in runs:
        ax[0, 0].plot(r["times"], r["theta"], label=f"{r['controller']} ({'inverted' if r['success'] else 'not inverted'})")
        ax[1, 0].step(r["times"][:-1], r["u"], where="post", lw=0.8, label=r["controller"])
    ax[0, 0].set_ylabel("theta [rad] (0, 2 pi upright)")
    ax[1, 0].set_ylabel(f"u [N] (|u| <= {u_max:g})")
    for f, r in zip(limits, search, strict=True):
        ax[2, 0].plot(r["times"], np.abs(np.angle(np.exp(1j * np.asarray(r["theta"])))), lw=0.8,
                      label=f"NVC {f:g} N: " + (f"{r['converged_at']:.1f} s" if r["success"] else "no"))
    ax[2, 0].set_ylabel("|theta| [rad]")
    ax[2, 0].set_xlabel("time [s]")
    for a in ax[:, 0]:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    ax[0, 0].set_title(f"Fig. 3: NVC vs single-action control at {u_max:g} N from theta0 = pi", fontsize=9)
    save_figure(fig, plot_path)


def plot_fig4a(data: dict, plot_path: str) -> None:
    """Plan cost and theta over time of every controller."""
    runs = data["runs"]
    fig, ax = new_figure(2, 1, size=(8.0, 6.0))
    for r in runs:
        lab = f"{r['controller']} ({r['compute_ms_median']:.1f} ms/step)"
        ax[0, 0].semilogy(r["times"][:-1], np.maximum(r["cost"], 1e-6), label=lab)
        ax[1, 0].plot(r["times"], r["theta"], label=r["controller"])
    ax[0, 0].set_ylabel("plan cost J")
    ax[1, 0].set_ylabel("theta [rad] (0, +-2 pi upright)")
    ax[1, 0].set_xlabel("time [s]")
    for a in ax[:, 0]:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    ax[0, 0].set_title("Fig. 4a: cart-pole from theta0 = pi, |u| <= 20 N", fontsize=9)
    save_figure(fig, plot_path)
