"""Text of the tables: numbers, Markdown tables, seconds, code blocks, statistics and plants."""

from __future__ import annotations

import math


def num(x, fmt: str = ".2f", none: str = "-") -> str:
    """``x`` formatted by ``fmt``; ``none`` for ``None`` or a float that is not finite."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, fmt)


def params_of(d: dict) -> dict:
    """A result's ``"params"`` with NVC's settings, nested under ``"nvc"``
    (:meth:`~nvc_pin.control.nvc_settings.NVCSettings.as_dict`), at the top level; ``{}`` for a
    result without parameters (a URDF run, a benchmark)."""
    p = dict(d.get("params") or {})
    p.update(p.pop("nvc", {}))
    return p


def table(header: list[str], rows: list[list]) -> str:
    """A Markdown table; a ``|`` inside a cell is escaped."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def seconds(x) -> str:
    """A time [s] as ``"1.52 s"`` (``"-"`` when not there)."""
    return num(x, ".2f") + (" s" if x is not None else "")


def code_block(text: str) -> str:
    """``text`` in a Markdown code block."""
    return "```text\n" + text.rstrip() + "\n```"


def stat(s: dict | None, unit: str) -> str:
    """``"mean +- std unit (n = n)"`` of a ``{"mean", "std", "n"}`` record (``"-"`` when ``n`` is 0)."""
    if not isinstance(s, dict) or not s.get("n"):
        return "-"
    return f"{num(s.get('mean'), '.3f')} +- {num(s.get('std'), '.3f')} {unit} (n = {s.get('n')})"


def plant_text(data: dict) -> str:
    """The plant a result ran on, in words (:func:`~nvc_pin.sim.plants.record.format_plant` of its ``"plant"``
    record; ``"-"`` without one)."""
    from nvc_pin.sim.plants.record import format_plant

    plant = data.get("plant")
    return format_plant(plant) if isinstance(plant, dict) else "-"
