"""The README's block between :data:`BEGIN` and :data:`END`: what the paper reports against what was
measured, and the speed, each row linking to its table on the results page."""

from __future__ import annotations

import re

from . import biped_tables, cartpole_tables
from .biped_tables import biped_plant
from .format import num, plant_text, table
from .headlines import headlines, merged_montecarlo
from .results import Result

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
#: what was measured, in one cell, per kind of the README's reproduction table
README_ROWS = {**cartpole_tables.README_ROWS, **biped_tables.README_ROWS}


def _link(r: Result, page: str) -> str:
    return f"[{r.name}]({page}#{r.name})"


def _summary_row(r: Result) -> str | None:
    """What was measured, in one cell, for the README's reproduction table (``None``: no row)."""
    row = README_ROWS.get(r.kind)
    return None if row is None else row(r.data)


def _speed_row(r: Result) -> tuple[str, str] | None:
    d = r.data
    if r.kind == "bench-cartpole":
        rows = d.get("controllers", {})
        cells = [f"{n} {num(row.get('median_ms'), '.3f')} ms" for n, row in rows.items()]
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
        what = f"`nvc-pin run cartpole`, {plant_text(d)}" if r.kind == "cartpole-run" else f"`nvc-pin urdf {d.get('robot')}`"
        return what + ", compute per control step", (f"median {num(ms.get('median'))} ms, real-time factor "
                                                     f"{num(d.get('realtime_factor'))}")
    if r.kind == "biped-run":
        return (f"biped walk ({biped_plant(d)}), whole closed loop",
                f"real-time factor {num(d.get('realtime_factor_with_plant'))}")
    return None


def readme_block(results: list[Result], page: str = "docs/results.md") -> str:
    """The README's two short tables (between :data:`BEGIN` and :data:`END`): the headline result
    of each experiment (:func:`headlines`) against the paper, and the speed."""
    repro, speed = [], []
    for head, others in headlines(results):
        row = merged_montecarlo(head, others) if head.kind == "montecarlo" else head
        more = f" (+{len(others)} more)" if others else ""
        text = _summary_row(row)
        if text is not None:
            repro.append([LABELS.get(head.kind, head.kind), PAPER.get(head.kind, "-"), text, _link(head, page) + more])
        if (s := _speed_row(head)) is not None:
            speed.append([s[0], s[1], _link(head, page)])
    out = [BEGIN, ""]
    out.append(table(["experiment", "paper", "nvc_pin", "table"], repro) if repro
               else f"(nothing measured yet: see [{page}]({page}))")
    out += ["", table(["speed", "measured", "table"], speed) if speed else "", "",
            f"{len(results)} tables in all, each with its command, date and machine: [{page}]({page}).", "", END]
    return "\n".join(out)


def update_readme(path: str, block: str) -> None:
    """Replace the block between :data:`BEGIN` and :data:`END` of ``path`` (both must be there)."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"tools.report: {path} has no {BEGIN} ... {END} block")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(pattern.sub(lambda _: block, text, count=1))
