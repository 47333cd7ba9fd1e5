"""The other results on the page: the speed benchmarks (``nvc-pin bench``), a URDF run, and any other
JSON object as a table of its scalar entries."""

from __future__ import annotations

from .format import code_block, num, plant_text, seconds, table


def _bench(d: dict, kind: str) -> str:
    """The benchmark's own table (``nvc-pin bench``'s text) in a code block."""
    from nvc_pin.experiments.bench.cartpole import format_cartpole
    from nvc_pin.experiments.bench.scaling import format_scaling

    return code_block(format_cartpole(d) if kind == "bench-cartpole" else format_scaling(d))


def _urdf_run(d: dict) -> str:
    ms = d.get("compute_ms_per_step", {})
    rows = [["robot", d.get("robot")], ["plant", plant_text(d)], ["duration", seconds(d.get("duration"))],
            ["reached", d.get("reached")], ["final position error", num(d.get("final_position_error"), ".3g")],
            ["compute per step", f"median {num(ms.get('median'))} ms, p90 {num(ms.get('p90'))} ms"],
            ["real-time factor", num(d.get("realtime_factor"))]]
    return table(["", ""], rows)


def generic_table(d: dict) -> str:
    """The scalar entries of a result other than its provenance, as a key/value table."""
    rows = [[k, v] for k, v in d.items() if isinstance(v, (str, int, float, bool)) and k != "provenance"]
    return table(["key", "value"], rows) if rows else "(no scalar entries)"


#: the table of each of these kinds on the page, from a result's data
PAGE_TABLES = {"bench-cartpole": lambda d: _bench(d, "bench-cartpole"),
               "bench-scaling": lambda d: _bench(d, "bench-scaling"), "urdf-run": _urdf_run, "other": generic_table}
