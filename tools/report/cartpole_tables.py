"""The cart-pole's results on the page and in the README: single runs, Monte Carlo (Fig. 4b), force
limits (Fig. 3), NVC/SAC/iLQR from hanging (Fig. 4a) and the sweep over Q (Fig. 5)."""

from __future__ import annotations

from .format import num, params_of, plant_text, seconds, table


def limit_value(smallest: dict | None) -> float | None:
    """Fig. 3's smallest inverting limit [N] from its record ``{"u_max": ..., ...}`` (``None``: none inverted)."""
    return None if smallest is None else smallest["u_max"]


def _iteration_setting(p: dict) -> str:
    """``", 3 iterations (until the first-order model fits), interpolated second candidate"``-like
    text of the NVC iteration options of a cart-pole result's parameters (:func:`params_of`)."""
    n = p["iterations"]
    how = "until the first-order model fits" if p["iterate"] == "until_fit" else "always"
    step = ", interpolated second candidate" if p["first_step"] == "interpolate" else ""
    return f", {n} iteration{'s' if n != 1 else ''} ({how}){step}"


def _cartpole_run(d: dict) -> str:
    p = params_of(d)
    ms = d.get("compute_ms_per_step", {})
    setting = "Table II (`--paper`)" if d.get("paper_setting") else "robust (default)"
    rows = [
        ["setting", f"{setting}: T = {p.get('horizon')} s, gamma = {p.get('gamma')}, rollout {p.get('rollout', '-')}"
                    + _iteration_setting(p)],
        ["plant", plant_text(d)],
        ["limit, start", f"|u| <= {p.get('u_max')} N, theta0 = {num(p.get('theta0'), '.3f')} rad, "
                         f"{num(d.get('duration'), 'g')} s"],
        ["result", "inverted" if d.get("success") else f"not inverted ({d.get('status')})"],
        ["converged at", seconds(d.get("converged_at"))],
        ["compute per step", f"median {num(ms.get('median'))} ms, p90 {num(ms.get('p90'))} ms"
                             + (" (generated step)" if d.get("generated_step") else "")],
        ["real-time factor", num(d.get("realtime_factor"))],
    ]
    return table(["", ""], rows)


def _montecarlo(d: dict) -> str:
    rows = []
    paper = d.get("paper", {})
    for name, s in d.get("summary", {}).items():
        conv = (f"{num(s.get('converged_min'))} / {num(s.get('converged_median'))} / "
                f"{num(s.get('converged_max'))}")
        ref = paper.get(name, {})
        ref_text = " ".join(str(v) if not isinstance(v, list) else f"{v[0]}-{v[1]} s" for v in ref.values()) or "-"
        rows.append([name, f"{s.get('successes')} of {s.get('trials')}", conv, num(s.get("compute_ms_median")),
                     ref_text])
    head = (f"{d.get('trials_per_controller')} initial angles uniform in [0, 2 pi) (seed {d.get('seed')}), "
            f"{num(d.get('duration'), 'g')} s each; plant: {plant_text(d)}.\n\n")
    return head + table(["controller", "inverted", "converged min / median / max [s]", "compute [ms/step]",
                          "paper"], rows)


def _fig3(d: dict) -> str:
    s = d.get("summary", {})
    rows = []
    for name in ("nvc", "sac"):
        if name in s:
            rows.append([f"{name} at {s.get('u_max')} N", "inverted" if s[name].get("success") else "not inverted",
                         seconds(s[name].get("converged_at"))])
    for r in s.get("limit_search", []):
        rows.append([f"nvc at {r['u_max']} N ({num(s.get('limit_duration'), 'g')} s)",
                     "inverted" if r.get("success") else "not inverted", seconds(r.get("converged_at"))])
    smallest = limit_value(s.get("smallest_limit"))
    rows.append(["smallest limit that inverts", "none of those tried" if smallest is None else f"{smallest:g} N", ""])
    paper = s.get("paper", {})
    tail = ("\n\nPaper: " + "; ".join(f"{k}: {v}" for k, v in paper.items())) if paper else ""
    return f"Plant: {plant_text(d)}.\n\n" + table(["run", "result", "converged at"], rows) + tail


def _fig4a(d: dict) -> str:
    rows = [[n, "inverted" if s.get("success") else "not inverted", seconds(s.get("converged_at")),
             num(s.get("final_cost"), ".4g"), num(s.get("compute_ms_median"))]
            for n, s in d.get("summary", {}).items()]
    return f"Plant: {plant_text(d)}.\n\n" + table(["controller", "result", "converged at", "final cost",
                                                "compute [ms/step]"], rows)


def _sweep(d: dict) -> str:
    qt, qx = d.get("q_theta", []), d.get("q_x", [])
    out = [f"{d.get('grid')} x {d.get('grid')} grid over {d.get('decades')} decades each way, "
           f"{num(d.get('duration'), 'g')} s per cell; plant: {plant_text(d)}.", ""]
    out.append(table(["controller", "inverted cells", "median final cost"],
                      [[n, f"{s.get('inverted')} of {s.get('cells')}", num(s.get("median_final_cost"), ".4g")]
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
                row.append("-" if c is None else (num(c.get("converged_at"), ".1f") if c.get("success") else "x"))
            rows.append(row)
        out += ["", f"{name}: converged at [s] per cell (x: not inverted); rows Q_theta, columns Q_x", "",
                table(["Q_theta \\ Q_x", *[f"{q:.3g}" for q in qx]], rows)]
    return "\n".join(out)


# ------------------------------------------------------------------ the README's rows
def _cartpole_run_row(d: dict) -> str:
    setting = "Table II" if d.get("paper_setting") else "robust"
    res = f"inverted at {seconds(d.get('converged_at'))}" if d.get("success") else "not inverted"
    return f"{setting} setting, {params_of(d).get('u_max')} N, {plant_text(d)}: {res}"


def _montecarlo_row(d: dict) -> str:
    parts = [f"{n} {s.get('successes')} of {s.get('trials')}"
             + (f", {num(s.get('converged_min'))}-{num(s.get('converged_max'))} s"
                if s.get("converged_min") is not None else "") for n, s in d.get("summary", {}).items()]
    return f"{plant_text(d)}: " + "; ".join(parts)


def _fig3_row(d: dict) -> str:
    s = d.get("summary", {})
    nvc, sac = s.get("nvc", {}), s.get("sac", {})
    return (f"{plant_text(d)}: at {s.get('u_max')} N NVC {'inverts' if nvc.get('success') else 'does not invert'}, "
            f"SAC {'inverts' if sac.get('success') else 'does not'}; smallest limit that inverts: "
            + ("none of those tried" if limit_value(s.get("smallest_limit")) is None
               else f"{limit_value(s['smallest_limit']):g} N"))


def _fig4a_row(d: dict) -> str:
    return f"{plant_text(d)}: " + "; ".join(
        f"{n} {'inverted at ' + seconds(s.get('converged_at')) if s.get('success') else 'not inverted'}"
        for n, s in d.get("summary", {}).items())


def _sweep_row(d: dict) -> str:
    return f"{plant_text(d)}: " + "; ".join(f"{n} {s.get('inverted')} of {s.get('cells')} cells inverted"
                                            for n, s in d.get("summary", {}).items())


#: the table of each cart-pole kind on the page, from a result's data
PAGE_TABLES = {"cartpole-run": _cartpole_run, "montecarlo": _montecarlo, "fig3": _fig3, "fig4a": _fig4a,
               "sweep": _sweep}
#: what was measured, in one cell of the README's table, per cart-pole kind
README_ROWS = {"cartpole-run": _cartpole_run_row, "montecarlo": _montecarlo_row, "fig3": _fig3_row,
               "fig4a": _fig4a_row, "sweep": _sweep_row}
