"""The result files of the page: every ``*.json`` of a folder, each recognised by its content."""

from __future__ import annotations

import glob
import json
import os
import sys
from dataclasses import dataclass
from typing import Literal

#: the kinds of result (:func:`kind_of`), in the order of the page's sections
Kind = Literal["cartpole-run", "montecarlo", "fig3", "fig4a", "sweep", "bench-cartpole", "bench-scaling", "biped-run",
               "biped-pushes", "biped-starts", "urdf-run", "other"]
#: section order and titles of the page
SECTIONS: dict[Kind, str] = {
    "cartpole-run": "Cart-pole: single runs (`nvc-pin run cartpole`)",
    "montecarlo": "Cart-pole: Monte Carlo over the initial angle (Fig. 4b)",
    "fig3": "Cart-pole: force limits, NVC against SAC (Fig. 3)",
    "fig4a": "Cart-pole: NVC, SAC and iLQR from hanging (Fig. 4a)",
    "sweep": "Cart-pole: sweep over the weights of Q (Fig. 5)",
    "bench-cartpole": "Speed: one control update on the cart-pole (`nvc-pin bench cartpole`)",
    "bench-scaling": "Speed: one iteration against horizon and model size (`nvc-pin bench scaling`)",
    "biped-run": "Biped: walking from rest (`nvc-pin run biped`, Figs. 6-7)",
    "biped-pushes": "Biped: torso pushes over the gait cycle (Fig. 8)",
    "biped-starts": "Biped: perturbed standing starts (`nvc-pin biped-starts`)",
    "urdf-run": "Any URDF to a goal posture (`nvc-pin urdf`)",
    "other": "Other results",
}


@dataclass
class Result:
    """One JSON file: ``path``, its ``name`` (file stem, also its anchor on the page), ``data``, ``kind``."""

    path: str
    name: str
    data: dict
    kind: Kind


def kind_of(data: dict) -> Kind:
    """The kind of a result (a key of :data:`SECTIONS`), from its content."""
    exp = str(data.get("experiment", ""))
    if exp == "montecarlo":
        return "montecarlo"
    if exp in ("fig3", "fig4a"):
        return exp
    if exp.startswith("sweep"):
        return "sweep"
    if "by_horizon" in data and "by_model" in data:
        return "bench-scaling"
    if "ratios" in data and "controllers" in data:
        return "bench-cartpole"
    if "fell" in data and "steps" in data:
        return "biped-run"
    if "phases" in data and "range_N" in data:
        return "biped-pushes"
    if "runs" in data and "failed_xi_rad" in data:
        return "biped-starts"
    if "reached" in data:
        return "urdf-run"
    if data.get("robot") == "cartpole" and "converged_at" in data:
        return "cartpole-run"
    return "other"


def load_results(folder: str) -> list[Result]:
    """Every ``*.json`` of ``folder`` (sorted by name); a file that is not a JSON object is skipped."""
    out = []
    for path in sorted(glob.glob(os.path.join(folder, "*.json"))):
        with open(path, encoding="utf-8") as fh:
            try:
                data = json.load(fh)
            except json.JSONDecodeError as exc:
                print(f"tools.report: skipped {path}: {exc}", file=sys.stderr)
                continue
        if isinstance(data, dict):
            name = os.path.splitext(os.path.basename(path))[0]
            out.append(Result(path, name, data, kind_of(data)))
    return out
