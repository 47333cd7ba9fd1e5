"""The results page (Markdown): a section per kind, a table per file, its provenance above it."""

from __future__ import annotations

import os

from . import biped_tables, cartpole_tables, other_tables
from .results import SECTIONS, Result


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


#: the table of each kind (a key of :data:`~tools.report.results.SECTIONS`), from a result's data
RENDERERS = {**cartpole_tables.PAGE_TABLES, **biped_tables.PAGE_TABLES, **other_tables.PAGE_TABLES}


def render_page(results: list[Result], source: str = "docs/results") -> str:
    """The whole results page (Markdown)."""
    out = ["# Measured results", "",
           f"Every table below is one JSON file of `{source}/`, written by the command printed above it "
           "(`--json FILE`), and this page is regenerated from them by", "",
           "```bash", f"python -m tools.report {source} --out docs/results.md --readme README.md", "```", "",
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
