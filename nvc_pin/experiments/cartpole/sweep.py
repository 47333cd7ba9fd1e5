"""Fig. 5: final cost over a log grid of the theta and x_c weights of Q, NVC beside iLQR.

Controllers can be run separately and their JSONs merged into one figure:
``nvc-pin sweep-merge nvc.json ilqr.json --json both.json --plot both.png`` (:func:`merge_sweeps`).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from ...exceptions import InvalidParameter
from ...sim.plants import PlantSpec
from ...systems.cartpole import CartPoleParams
from ..common import new_figure, plant_record, run_cartpole, save_figure, write_json
from ..parallel import parallel_map
from .montecarlo import drop_partial_log, partial_log


def weight_grid(nominal: float, grid: int, decades: float) -> np.ndarray:
    """``grid`` log-spaced weights from ``nominal 10^-decades`` to ``nominal 10^decades``."""
    return nominal * np.logspace(-decades, decades, int(grid))


def _cell(item, params: CartPoleParams, duration: float, plant: PlantSpec | None = None) -> dict:
    name, i, j, q_theta, q_x = item
    r = run_cartpole(name, np.pi, duration, params, Q_paper=(q_x, 0.0, q_theta, 0.0), plant=plant)
    x, _, th, _ = r["final_state_paper"]
    q = params.Q_paper
    r.update(i=i, j=j, q_theta=q_theta, q_x=q_x,
             final_cost_table2=0.5 * (q[0] * x * x + q[2] * th * th))  # same yardstick for every cell
    return r


def sweep_q(controllers=("nvc", "ilqr"), grid: int = 7, decades: float = 2.0, duration: float = 15.0, jobs: int = 1,
            backend: str = "joblib", scheduler: str | None = None, json_path: str | None = None,
            plot_path: str | None = None, params: CartPoleParams | None = None, progress: bool = True,
            plant: PlantSpec | None = None) -> dict:
    """Every controller from theta0 = pi on every ``(q_theta, q_x)`` of the grid (other weights 0), on
    ``plant`` (default RK4, 5 substeps; the same noise in every cell)."""
    p = params or CartPoleParams()
    record = plant_record(plant, p)
    th_w = weight_grid(p.Q_paper[2], grid, decades)
    x_w = weight_grid(p.Q_paper[0], grid, decades)
    items = [(c, i, j, float(th_w[i]), float(x_w[j])) for c in controllers for i in range(grid) for j in range(grid)]
    res = parallel_map(partial(_cell, params=p, duration=float(duration), plant=plant), items, jobs=jobs, backend=backend,
                       scheduler=scheduler, desc="sweep", progress=progress, on_result=partial_log(json_path))
    summary = {}
    for c in controllers:
        rs = [r for r in res if r["controller"] == c]
        summary[c] = {"cells": len(rs), "inverted": sum(r["success"] for r in rs),
                      "median_final_cost": float(np.median([r["final_cost"] for r in rs]))}
    data = {"experiment": "sweep-q", "system": "cartpole", "duration": float(duration), "grid": int(grid),
            "decades": float(decades), "q_theta": th_w.tolist(), "q_x": x_w.tolist(), "params": p.as_dict(),
            "plant": record, "summary": summary, "cells": res}
    write_json(json_path, data)
    drop_partial_log(json_path)
    if plot_path:
        plot_sweep(data, plot_path)
    return data


def plot_sweep(data: dict, path: str) -> None:
    """One heatmap of log10 final cost per controller; inverted cells marked with a dot."""
    cs = list(data["summary"])
    fig, ax = new_figure(1, len(cs), size=(4.2 * len(cs) + 0.8, 4.0))
    g = data["grid"]
    logs = []
    for c in cs:
        M = np.full((g, g), np.nan)
        for r in data["cells"]:
            if r["controller"] == c:
                M[r["j"], r["i"]] = np.log10(max(r["final_cost"], 1e-12)) if np.isfinite(r["final_cost"]) else np.nan
        logs.append(M)
    finite = np.concatenate([m[np.isfinite(m)] for m in logs]) if logs else np.array([0.0])
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    # cell edges half a grid step beyond the first and last weights, so each cell is centred on its weight
    lt, lx = np.log10(data["q_theta"]), np.log10(data["q_x"])
    ht, hx = (lt[-1] - lt[0]) / max(g - 1, 1) / 2, (lx[-1] - lx[0]) / max(g - 1, 1) / 2
    ext = [lt[0] - ht, lt[-1] + ht, lx[0] - hx, lx[-1] + hx]
    for k, (c, M) in enumerate(zip(cs, logs, strict=True)):
        a = ax[0, k]
        im = a.imshow(M, origin="lower", extent=ext, aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        ok = [r for r in data["cells"] if r["controller"] == c and r["success"]]
        a.plot(np.log10([r["q_theta"] for r in ok]), np.log10([r["q_x"] for r in ok]), "w.", ms=5)
        s = data["summary"][c]
        a.set_title(f"{c}: {s['inverted']}/{s['cells']} inverted (dots)", fontsize=9)
        a.set_xlabel("log10 Q_theta")
        a.set_ylabel("log10 Q_x")
    fig.colorbar(im, ax=ax[0, -1], label=f"log10 final plan cost J at {data['duration']:g} s")
    save_figure(fig, path)


def merge_sweeps(datas: list[dict]) -> dict:
    """One sweep from several (e.g. NVC's and iLQR's run separately): the same grid, duration and
    parameters are required; cells and summaries are concatenated in the given order.

    Raises:
        InvalidParameter: the sweeps differ in grid, weights, duration, parameters or plant, or repeat a
            controller.
    """
    if not datas:
        raise InvalidParameter("sweeps", "none", "at least one sweep JSON")
    first = datas[0]
    keys = ("grid", "decades", "duration", "q_theta", "q_x", "params", "plant")
    out = {k: first.get(k) for k in ("experiment", "system") + keys}
    out["summary"], out["cells"], out["code_versions"] = {}, [], {}
    for d in datas:
        for k in keys:
            if d.get(k) != first[k]:
                raise InvalidParameter(f"sweep {k}", d.get(k), f"the first sweep's {first[k]!r}")
        for c, s in d["summary"].items():
            if c in out["summary"]:
                raise InvalidParameter("controller", c, "each controller in one sweep only")
            out["summary"][c] = s
            out["code_versions"][c] = d.get("code_version", "unknown")
        out["cells"].extend(d["cells"])
    return out

