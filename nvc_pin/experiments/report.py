"""``python -m nvc_pin.experiments.report docs/results --out docs/results.md [--readme README.md]``: the results page.

Reads every ``*.json`` of a folder, each one result that a command wrote with ``--json FILE``
(``nvc-pin run cartpole|biped``, ``nvc-pin urdf``, ``nvc-pin montecarlo``, ``nvc-pin figure
fig3|fig4a``, ``nvc-pin sweep``, ``nvc-pin biped-pushes``, ``nvc-pin bench cartpole|scaling``),
recognises its kind from its content (:func:`kind_of`) and writes one Markdown page: a section
per kind, a table per file, and above each table the command that wrote it, its date, the
machine and the code (the file's ``"provenance"``, :mod:`nvc_pin.experiments.provenance`). A file without
provenance says so. ``--readme`` also rewrites the block between ``<!-- results:begin -->`` and
``<!-- results:end -->`` of that file with two short tables (what the paper reports against what
was measured, and the speed), each row linking to its table on the page.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import re
import sys
from dataclasses import dataclass

#: section order and titles of the page
SECTIONS = {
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
#: what the paper reports, for the rows of the README's table
PAPER = {
    "cartpole-run": "inverts from hanging at 20 N",
    "montecarlo": "NVC 50 of 50, 4.7-10.1 s; SAC 0 of 50",
    "fig3": "NVC inverts at 5 N (1 N given the time); SAC needs >= 15 N",
    "fig4a": "NVC and both iLQG invert; SAC does not",
    "sweep": "NVC robust over almost two decades of Q; iLQG less so",
    "biped-run": "walks from rest, quasi-periodic gait",
    "biped-pushes": "tolerates -32 N to +18 N",
    "biped-starts": "- (walks from rest only)",
}
#: the experiment column of the README's table
LABELS = {
    "cartpole-run": "cart-pole swing-up from hanging",
    "montecarlo": "Monte Carlo over the initial angle (Fig. 4b)",
    "fig3": "force limits, NVC against SAC (Fig. 3)",
    "fig4a": "NVC, SAC and iLQR from hanging (Fig. 4a)",
    "sweep": "sweep over the weights of Q (Fig. 5)",
    "biped-run": "biped walk from rest (Figs. 6-7)",
    "biped-pushes": "biped torso pushes (Fig. 8)",
    "biped-starts": "biped perturbed standing starts",
}
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


@dataclass
class Result:
    """One JSON file: ``path``, its ``name`` (file stem, also its anchor on the page), ``data``, ``kind``."""

    path: str
    name: str
    data: dict
    kind: str


def kind_of(data: dict) -> str:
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
                print(f"nvc_pin.experiments.report: skipped {path}: {exc}", file=sys.stderr)
                continue
        if isinstance(data, dict):
            name = os.path.splitext(os.path.basename(path))[0]
            out.append(Result(path, name, data, kind_of(data)))
    return out


# ------------------------------------------------------------------ formatting helpers
def _num(x, fmt: str = ".2f", none: str = "-") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, fmt)


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _plant(data: dict) -> str:
    plant = data.get("plant")
    if not isinstance(plant, dict):
        return "-"
    try:
        from ..cli.plant import format_plant

        return format_plant(plant)
    except Exception:  # a record of another version: its kind is enough
        return str(plant.get("kind", plant.get("plant", "-")))


def machine_text(prov: dict) -> str:
    """``"AMD EPYC, 2 cores, load 1.2"`` from a provenance record."""
    m = prov.get("machine") or {}
    load = m.get("load_average")
    return f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores" + (f", load {load[0]:g}" if load else "")


def provenance_text(r: Result) -> str:
    """The lines above a table: command, date, machine, versions, code, plant."""
    prov = r.data.get("provenance")
    if not isinstance(prov, dict):
        extra = f" Machine: {r.data['machine']}." if isinstance(r.data.get("machine"), str) else ""
        return f"File `{os.path.basename(r.path)}`. Command and date: not recorded in the file.{extra}"
    versions = prov.get("versions") or {}
    native = prov.get("native") or {}
    fallback = [f"{n} {k}" for n, k in native.items() if k != "ok"]
    lines = [
        f"Command: `{prov.get('command', '?')}`",
        f"Run {str(prov.get('date', '?')).replace('T', ' ')} on {machine_text(prov)}; "
        f"nvc_pin {versions.get('nvc_pin', '?')} ({prov.get('code_version', '?')}), "
        f"Pinocchio {versions.get('pinocchio', '?')}; file `{os.path.basename(r.path)}`",
    ]
    if fallback:
        lines.append("Compiled modules not in use: " + ", ".join(fallback))
    return "  \n".join(lines)


def _seconds(x) -> str:
    return _num(x, ".2f") + (" s" if x is not None else "")


# ------------------------------------------------------------------ one table per kind
def _limit_value(smallest) -> float | None:
    """Fig. 3's smallest inverting limit [N]: a number (older files) or ``{"u_max": ..., ...}``."""
    return smallest.get("u_max") if isinstance(smallest, dict) else smallest


def _iteration_setting(p: dict) -> str:
    """``", up to N iterations until the model fits, interpolated first step"``-like text for the
    NVC iteration options a cart-pole JSON records ('' for files from before they existed)."""
    if "iterate" not in p:
        return ""
    how = "until the first-order model fits" if p["iterate"] == "until_fit" else "always"
    step = ", interpolated second candidate" if p.get("first_step") == "interpolate" else ""
    return f", {p.get('iterations')} iterations ({how}){step}"


def _cartpole_run(d: dict) -> str:
    p = d.get("params", {})
    ms = d.get("compute_ms_per_step", {})
    setting = "Table II (`--paper`)" if d.get("paper_setting") else "robust (default)"
    rows = [
        ["setting", f"{setting}: T = {p.get('horizon')} s, gamma = {p.get('gamma')}, rollout {p.get('rollout', '-')}"
                    + _iteration_setting(p)],
        ["plant", _plant(d)],
        ["limit, start", f"|u| <= {p.get('u_max')} N, theta0 = {_num(p.get('theta0'), '.3f')} rad, "
                         f"{_num(d.get('duration'), 'g')} s"],
        ["result", "inverted" if d.get("success") else f"not inverted ({d.get('status')})"],
        ["converged at", _seconds(d.get("converged_at"))],
        ["compute per step", f"median {_num(ms.get('median'))} ms, p90 {_num(ms.get('p90'))} ms"
                             + (" (generated step)" if d.get("generated_step") else "")],
        ["real-time factor", _num(d.get("realtime_factor"))],
    ]
    return _table(["", ""], rows)


def _montecarlo(d: dict) -> str:
    rows = []
    paper = d.get("paper", {})
    for name, s in d.get("summary", {}).items():
        conv = (f"{_num(s.get('converged_min'))} / {_num(s.get('converged_median'))} / "
                f"{_num(s.get('converged_max'))}")
        ref = paper.get(name, {})
        ref_text = " ".join(str(v) if not isinstance(v, list) else f"{v[0]}-{v[1]} s" for v in ref.values()) or "-"
        rows.append([name, f"{s.get('successes')} of {s.get('trials')}", conv, _num(s.get("compute_ms_median")),
                     ref_text])
    head = (f"{d.get('trials_per_controller')} initial angles uniform in [0, 2 pi) (seed {d.get('seed')}), "
            f"{_num(d.get('duration'), 'g')} s each; plant: {_plant(d)}.\n\n")
    return head + _table(["controller", "inverted", "converged min / median / max [s]", "compute [ms/step]",
                          "paper"], rows)


def _fig3(d: dict) -> str:
    s = d.get("summary", {})
    rows = []
    for name in ("nvc", "sac"):
        if name in s:
            rows.append([f"{name} at {s.get('u_max')} N", "inverted" if s[name].get("success") else "not inverted",
                         _seconds(s[name].get("converged_at"))])
    for r in s.get("limit_search", []):
        if isinstance(r, dict):
            limit = r.get("u_max", r.get("limit"))
            rows.append([f"nvc at {limit} N ({_num(s.get('limit_duration'), 'g')} s)",
                         "inverted" if r.get("success") else "not inverted", _seconds(r.get("converged_at"))])
    smallest = _limit_value(s.get("smallest_limit"))
    rows.append(["smallest limit that inverts", "none of those tried" if smallest is None else f"{smallest:g} N", ""])
    paper = s.get("paper", {})
    tail = ("\n\nPaper: " + "; ".join(f"{k}: {v}" for k, v in paper.items())) if paper else ""
    return f"Plant: {_plant(d)}.\n\n" + _table(["run", "result", "converged at"], rows) + tail


def _fig4a(d: dict) -> str:
    rows = [[n, "inverted" if s.get("success") else "not inverted", _seconds(s.get("converged_at")),
             _num(s.get("final_cost"), ".4g"), _num(s.get("compute_ms_median"))]
            for n, s in d.get("summary", {}).items()]
    return f"Plant: {_plant(d)}.\n\n" + _table(["controller", "result", "converged at", "final cost",
                                                "compute [ms/step]"], rows)


def _sweep(d: dict) -> str:
    qt, qx = d.get("q_theta", []), d.get("q_x", [])
    out = [f"{d.get('grid')} x {d.get('grid')} grid over {d.get('decades')} decades each way, "
           f"{_num(d.get('duration'), 'g')} s per cell; plant: {_plant(d)}.", ""]
    out.append(_table(["controller", "inverted cells", "median final cost"],
                      [[n, f"{s.get('inverted')} of {s.get('cells')}", _num(s.get("median_final_cost"), ".4g")]
                       for n, s in d.get("summary", {}).items()]))
    for name in d.get("summary", {}):
        cells = {(c.get("i"), c.get("j")): c for c in d.get("cells", []) if c.get("controller") == name}
        if not cells or not qt or not qx:
            continue
        rows = []
        for i, q in enumerate(qt):
            row = [f"{q:.3g}"]
            for j in range(len(qx)):
                c = cells.get((i, j))
                row.append("-" if c is None else (_num(c.get("converged_at"), ".1f") if c.get("success") else "x"))
            rows.append(row)
        out += ["", f"{name}: converged at [s] per cell (x: not inverted); rows Q_theta, columns Q_x", "",
                _table(["Q_theta \\ Q_x", *[f"{q:.3g}" for q in qx]], rows)]
    return "\n".join(out)


def _code_block(text: str) -> str:
    return "```text\n" + text.rstrip() + "\n```"


def _bench(d: dict, kind: str) -> str:
    try:
        from .bench.cartpole import format_cartpole
        from .bench.scaling import format_scaling

        return _code_block(format_cartpole(d) if kind == "bench-cartpole" else format_scaling(d))
    except Exception as exc:  # a file of another version of the benchmark
        return f"(not rendered: {type(exc).__name__}: {exc})\n\n" + _generic(d)


def _stat(s: dict | None, unit: str) -> str:
    if not isinstance(s, dict) or not s.get("n"):
        return "-"
    return f"{_num(s.get('mean'), '.3f')} +- {_num(s.get('std'), '.3f')} {unit} (n = {s.get('n')})"


def _biped_run(d: dict) -> str:
    p = d.get("params", {})
    ms = d.get("compute_ms_per_step", {})
    contact = d.get("contact", {}).get("normal_force_N", {})
    rows = [
        ["setting", f"T = {p.get('horizon')} s, gamma = {p.get('gamma')}, R = {p.get('R')}, "
                    f"|u| <= {p.get('u_max')} N m, {_num(d.get('duration'), 'g')} s"],
        ["plant", f"{p.get('plant_scheme', '-')} with {p.get('plant_substeps', '-')} substeps per period"],
        ["fell", f"{d.get('fell')} ({d.get('status')})"],
        ["steps, distance", f"{d.get('steps')} steps, {_num(d.get('distance'), '.2f')} m"],
        ["speed", f"mean {_num(d.get('mean_speed'), '.3f')} m/s, steady {_num(d.get('steady_speed'), '.3f')} m/s"],
        ["step length", _stat(d.get("step_length"), "m")],
        ["step time", _stat(d.get("step_time"), "s")],
        ["torso kicks", str(d.get("kicks", 0))],
        ["stance normal force", f"{_num(contact.get('min'), '.0f')}-{_num(contact.get('max'), '.0f')} N"],
        ["compute per step", f"median {_num(ms.get('median'))} ms, p90 {_num(ms.get('p90'))} ms"],
        ["real-time factor", f"controller {_num(d.get('realtime_factor'))}, whole loop "
                             f"{_num(d.get('realtime_factor_with_plant'))}"],
    ]
    return _table(["", ""], rows)


def _biped_pushes(d: dict) -> str:
    rows = [[_num(ph.get("phase"), ".2f"), _num(ph.get("positive", {}).get("force_N"), "+.0f"),
             _num(ph.get("negative", {}).get("force_N"), "+.0f")] for ph in d.get("phases", [])]
    lo, hi = (d.get("range_N") or [None, None])[:2]
    head = (f"Pulses of {_num(d.get('pulse_s'), 'g')} s on the torso after {_num(d.get('settle_s'), 'g')} s of "
            f"walking, forces on a grid of {_num(d.get('df_N'), 'g')} N; range {_num(lo, '+.0f')} to "
            f"{_num(hi, '+.0f')} N (paper: -32 to +18 N).\n\n")
    return head + _table(["phase of the cycle", "largest forward push [N]", "largest backward push [N]"], rows)


def _biped_starts(d: dict) -> str:
    p = d.get("params", {})
    head = (f"{d.get('walked')} of {d.get('trials')} starts walk {_num(d.get('duration_s'), 'g')} s (seed "
            f"{d.get('seed')}, T = {p.get('horizon')} s, start-up {p.get('startup')}, backward steps "
            f"{'on' if p.get('backward_steps') else 'off'}); xi of the starts that fell [rad]: "
            f"{', '.join(_num(x, '+.3f') for x in d.get('failed_xi_rad', [])) or 'none'}.\n\n")
    rows = [[r.get("index"), _num(r.get("xi_rad"), "+.3f"), "walked" if r.get("walked") else "fell", r.get("steps"),
             ", ".join(f"{_num(v, 'g')}" for v in (r.get("startup") or {}).get("kick", {}).values()) or "-",
             r.get("status")] for r in d.get("runs", [])]
    return head + _table(["start", "xi [rad]", "", "steps", "kick (u_s, u_m, duration)", "status"], rows)


def _urdf_run(d: dict) -> str:
    ms = d.get("compute_ms_per_step", {})
    rows = [["robot", d.get("robot")], ["plant", _plant(d)], ["duration", _seconds(d.get("duration"))],
            ["reached", d.get("reached")], ["final position error", _num(d.get("final_position_error"), ".3g")],
            ["compute per step", f"median {_num(ms.get('median'))} ms, p90 {_num(ms.get('p90'))} ms"],
            ["real-time factor", _num(d.get("realtime_factor"))]]
    return _table(["", ""], rows)


def _generic(d: dict) -> str:
    rows = [[k, v] for k, v in d.items() if isinstance(v, (str, int, float, bool)) and k != "provenance"]
    return _table(["key", "value"], rows) if rows else "(no scalar entries)"


RENDERERS = {
    "cartpole-run": _cartpole_run, "montecarlo": _montecarlo, "fig3": _fig3, "fig4a": _fig4a, "sweep": _sweep,
    "bench-cartpole": lambda d: _bench(d, "bench-cartpole"), "bench-scaling": lambda d: _bench(d, "bench-scaling"),
    "biped-run": _biped_run, "biped-pushes": _biped_pushes, "biped-starts": _biped_starts,
    "urdf-run": _urdf_run, "other": _generic,
}


def render_page(results: list[Result], source: str = "docs/results") -> str:
    """The whole results page (Markdown)."""
    out = ["# Measured results", "",
           f"Every table below is one JSON file of `{source}/`, written by the command printed above it "
           "(`--json FILE`), and this page is regenerated from them by", "",
           "```bash", f"python -m nvc_pin.experiments.report {source} --out docs/results.md --readme README.md", "```", "",
           "Times are wall-clock on the machine named; closed-loop results follow the plant and the setting "
           "each table states."]
    for kind, title in SECTIONS.items():
        members = [r for r in results if r.kind == kind]
        if not members:
            continue
        out += ["", f"## {title}"]
        for r in members:
            out += ["", f'<a id="{r.name}"></a>', f"### {r.name}", "", provenance_text(r), "",
                    RENDERERS[kind](r.data)]
    if not results:
        out += ["", f"(no results yet: `{source}/` holds no JSON file)"]
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ the README's block
def _link(r: Result, page: str) -> str:
    return f"[{r.name}]({page}#{r.name})"


def _summary_row(r: Result) -> str | None:
    """What was measured, in one cell, for the README's reproduction table."""
    d = r.data
    if r.kind == "cartpole-run":
        setting = "Table II" if d.get("paper_setting") else "robust"
        res = f"inverted at {_seconds(d.get('converged_at'))}" if d.get("success") else "not inverted"
        return f"{setting} setting, {d.get('params', {}).get('u_max')} N, {_plant(d)}: {res}"
    if r.kind == "montecarlo":
        parts = [f"{n} {s.get('successes')} of {s.get('trials')}"
                 + (f", {_num(s.get('converged_min'))}-{_num(s.get('converged_max'))} s"
                    if s.get("converged_min") is not None else "") for n, s in d.get("summary", {}).items()]
        return f"{_plant(d)}: " + "; ".join(parts)
    if r.kind == "fig3":
        s = d.get("summary", {})
        nvc, sac = s.get("nvc", {}), s.get("sac", {})
        return (f"{_plant(d)}: at {s.get('u_max')} N NVC {'inverts' if nvc.get('success') else 'does not invert'}, "
                f"SAC {'inverts' if sac.get('success') else 'does not'}; smallest limit that inverts: "
                + ("none of those tried" if _limit_value(s.get("smallest_limit")) is None
                   else f"{_limit_value(s['smallest_limit']):g} N"))
    if r.kind == "fig4a":
        return f"{_plant(d)}: " + "; ".join(
            f"{n} {'inverted at ' + _seconds(s.get('converged_at')) if s.get('success') else 'not inverted'}"
            for n, s in d.get("summary", {}).items())
    if r.kind == "sweep":
        return f"{_plant(d)}: " + "; ".join(f"{n} {s.get('inverted')} of {s.get('cells')} cells inverted"
                                            for n, s in d.get("summary", {}).items())
    if r.kind == "biped-run":
        fell = "fell" if d.get("fell") else "no fall"
        return (f"{_biped_plant(d)}, T = {d.get('params', {}).get('horizon')} s, {_num(d.get('duration'), 'g')} s: {fell}, "
                f"{d.get('steps')} steps, {_num(d.get('mean_speed'), '.2f')} m/s")
    if r.kind == "biped-starts":
        p = d.get("params", {})
        return (f"T = {p.get('horizon')} s, seed {d.get('seed')}: {d.get('walked')} of {d.get('trials')} walk "
                f"{_num(d.get('duration_s'), 'g')} s (backward steps {'on' if p.get('backward_steps') else 'off'})")
    if r.kind == "biped-pushes":
        lo, hi = (d.get("range_N") or [None, None])[:2]
        every = d.get("tolerated_everywhere_N") or [None, None]
        per = "; ".join(f"{_num(ph.get('phase'), '.1f')}: {_num((ph.get('contiguous_range_N') or [None])[0], '+.0f')}"
                        f" to {_num((ph.get('contiguous_range_N') or [None, None])[1], '+.0f')}"
                        for ph in d.get("phases", []))
        return (f"{_num(lo, '+.0f')} N to {_num(hi, '+.0f')} N; at every phase {_num(every[0], '+.0f')} to "
                f"{_num(every[1], '+.0f')} N; per phase of the cycle [N]: {per}")
    return None


def _biped_plant(d: dict) -> str:
    p = d.get("params", {})
    kind = p.get("plant", "hybrid")
    return {"hybrid": f"Pinocchio by {p.get('plant_scheme', 'rk4').upper()}", "mujoco": "MuJoCo"}.get(kind, str(kind))


def _speed_row(r: Result) -> tuple[str, str] | None:
    d = r.data
    if r.kind == "bench-cartpole":
        rows = d.get("controllers", {})
        cells = [f"{n} {_num(row.get('median_ms'), '.3f')} ms" for n, row in rows.items()]
        return "cart-pole, one control update (median)", "; ".join(cells)
    if r.kind == "bench-scaling":
        ratios = [row.get("nvc_ilqr_ratio") for row in d.get("by_horizon", []) + d.get("by_model", [])
                  if row.get("nvc_ilqr_ratio") is not None]
        if ratios:
            return "NVC / iLQR time per iteration, all horizons and models", f"{min(ratios):.2f}-{max(ratios):.2f}"
    if r.kind == "cartpole-run" and d.get("paper_setting"):
        return None  # the speed of the default setting only
    if r.kind in ("cartpole-run", "urdf-run"):
        ms = d.get("compute_ms_per_step", {})
        what = f"`nvc-pin run cartpole`, {_plant(d)}" if r.kind == "cartpole-run" else f"`nvc-pin urdf {d.get('robot')}`"
        return what + ", compute per control step", (f"median {_num(ms.get('median'))} ms, real-time factor "
                                                     f"{_num(d.get('realtime_factor'))}")
    if r.kind == "biped-run":
        return (f"biped walk ({_biped_plant(d)}), whole closed loop",
                f"real-time factor {_num(d.get('realtime_factor_with_plant'))}")
    return None


#: plants in the order a headline row prefers them (a plant that is not the model first)
PLANT_ORDER = ("rk4", "hybrid", "mujoco", "model")


def _plant_kind(d: dict) -> str:
    plant = d.get("plant")
    if isinstance(plant, dict):
        return str(plant.get("kind", plant.get("plant", "-")))
    return str(plant or d.get("params", {}).get("plant", "-"))


def _paper(d: dict) -> bool:
    return bool(d.get("paper_setting")) or d.get("params", {}).get("rollout") == "open"


def changes(d: dict) -> int:
    """How many ways a result departs from its experiment's plain setting (noise, a delay, changed
    masses or damping, another force limit or torso mass, controller overrides)."""
    plant = d.get("plant") if isinstance(d.get("plant"), dict) else {}
    params = d.get("params", {})
    n = sum(bool(plant.get(k)) for k in ("noise", "delay", "scale_mass", "damping"))
    n += params.get("u_max", 20.0) != 20.0 and d.get("robot", "cartpole") == "cartpole" and "fell" not in d
    n += params.get("torso_mass_scale", 1.0) != 1.0
    return n + bool(d.get("overrides"))


def _group(r: Result) -> tuple:
    """The rows of the README: one per kind, and per setting and plant where those change the story."""
    if r.kind == "cartpole-run":
        return (_paper(r.data), _plant_kind(r.data) == "model")
    if r.kind == "montecarlo":
        return (_paper(r.data), _plant_kind(r.data))
    if r.kind == "biped-run":  # Table II's T = 1.0 s and another horizon are different stories
        return (_plant_kind(r.data), r.data.get("params", {}).get("horizon"))
    if r.kind == "biped-starts":
        return (r.data.get("seed"),)
    return ()


def _rank(r: Result) -> tuple:
    plant = _plant_kind(r.data)
    return (changes(r.data), PLANT_ORDER.index(plant) if plant in PLANT_ORDER else len(PLANT_ORDER),
            -float(r.data.get("duration") or 0.0), r.name)


def headlines(results: list[Result]) -> list[tuple[Result, list[Result]]]:
    """One ``(headline, others)`` per kind and :func:`_group`: the plainest result (fewest
    :func:`changes`, a plant that is not the model, the longest) and the rest of its group."""
    groups: dict[tuple, list[Result]] = {}
    for r in results:
        groups.setdefault((list(SECTIONS).index(r.kind), r.kind, *_group(r)), []).append(r)
    out = []
    for key in sorted(groups, key=str):
        members = sorted(groups[key], key=_rank)
        out.append((members[0], members[1:]))
    def order(ho):
        plant = _plant_kind(ho[0].data)
        return (list(SECTIONS).index(ho[0].kind), _paper(ho[0].data),
                PLANT_ORDER.index(plant) if plant in PLANT_ORDER else len(PLANT_ORDER), ho[0].name)

    return sorted(out, key=order)


def _merged_montecarlo(head: Result, others: list[Result]) -> Result:
    """The headline Monte Carlo with the controllers of its plain companions (same trials, seed,
    duration) added, e.g. SAC's run beside NVC's."""
    d = dict(head.data, summary=dict(head.data.get("summary", {})))
    same = ("trials_per_controller", "seed", "duration")
    for o in others:
        if changes(o.data) == 0 and all(o.data.get(k) == head.data.get(k) for k in same):
            for name, s in o.data.get("summary", {}).items():
                d["summary"].setdefault(name, s)
    return Result(head.path, head.name, d, head.kind)


def readme_block(results: list[Result], page: str = "docs/results.md") -> str:
    """The README's two short tables (between :data:`BEGIN` and :data:`END`): the headline result
    of each experiment (:func:`headlines`) against the paper, and the speed."""
    repro, speed = [], []
    for head, others in headlines(results):
        row = _merged_montecarlo(head, others) if head.kind == "montecarlo" else head
        more = f" (+{len(others)} more)" if others else ""
        text = _summary_row(row)
        if text is not None:
            repro.append([LABELS.get(head.kind, head.kind), PAPER.get(head.kind, "-"), text, _link(head, page) + more])
        if (s := _speed_row(head)) is not None:
            speed.append([s[0], s[1], _link(head, page)])
    out = [BEGIN, ""]
    out.append(_table(["experiment", "paper", "nvc_pin", "table"], repro) if repro
               else f"(nothing measured yet: see [{page}]({page}))")
    out += ["", _table(["speed", "measured", "table"], speed) if speed else "", "",
            f"{len(results)} tables in all, each with its command, date and machine: [{page}]({page}).", "", END]
    return "\n".join(out)


def update_readme(path: str, block: str) -> None:
    """Replace the block between :data:`BEGIN` and :data:`END` of ``path`` (both must be there)."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"nvc_pin.experiments.report: {path} has no {BEGIN} ... {END} block")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(pattern.sub(lambda _: block, text, count=1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nvc_pin.experiments.report", description=__doc__.split("\n")[0])
    ap.add_argument("folder", help="the folder of JSON files, e.g. docs/results")
    ap.add_argument("--out", default="docs/results.md", help="the page to write (default docs/results.md)")
    ap.add_argument("--readme", default=None, help="also rewrite the results block of this file (e.g. README.md)")
    args = ap.parse_args(argv)
    results = load_results(args.folder)
    source = os.path.normpath(args.folder)
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write(render_page(results, source))
    if args.readme:
        page = os.path.relpath(args.out, os.path.dirname(os.path.abspath(args.readme)))
        update_readme(args.readme, readme_block(results, page))
    print(f"nvc_pin.experiments.report: {len(results)} results -> {args.out}" + (f" and {args.readme}" if args.readme else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
