"""The biped's results on the page and in the README: walking from rest (Figs. 6-7), torso pushes
(Fig. 8) and perturbed standing starts."""

from __future__ import annotations

from .format import num, params_of, stat, table


def biped_plant(d: dict) -> str:
    """The biped's plant in words: ``"Pinocchio by RK4"`` (the hybrid plant and its scheme) or ``"MuJoCo"``."""
    p = params_of(d)
    kind = p["plant"]
    return {"hybrid": f"Pinocchio by {p['plant_scheme'].upper()}", "mujoco": "MuJoCo"}.get(kind, str(kind))


def iterations_note(d: dict) -> str:
    """``", 3 iterations per step"``, or ``", 1 iteration per step (the paper's loop)"``: Algorithm I's
    iterations per control step of a walk."""
    n = params_of(d)["iterations"]
    return f", {n} iterations per step" if n != 1 else ", 1 iteration per step (the paper's loop)"


def _biped_run(d: dict) -> str:
    p = params_of(d)
    ms = d.get("compute_ms_per_step", {})
    contact = d.get("contact", {}).get("normal_force_N", {})
    rows = [
        ["setting", f"T = {p.get('horizon')} s, gamma = {p.get('gamma')}, R = {p.get('R')}, "
                    f"|u| <= {p.get('u_max')} N m{iterations_note(d)}, {num(d.get('duration'), 'g')} s"],
        ["plant", f"{p.get('plant_scheme', '-')} with {p.get('plant_substeps', '-')} substeps per period"],
        ["fell", f"{d.get('fell')} ({d.get('status')})"],
        ["steps, distance", f"{d.get('steps')} steps, {num(d.get('distance'), '.2f')} m"],
        ["speed", f"mean {num(d.get('mean_speed'), '.3f')} m/s, steady {num(d.get('steady_speed'), '.3f')} m/s"],
        ["step length", stat(d.get("step_length"), "m")],
        ["step time", stat(d.get("step_time"), "s")],
        ["torso kicks", str(d.get("kicks", 0))],
        ["stance normal force", f"{num(contact.get('min'), '.0f')}-{num(contact.get('max'), '.0f')} N"],
        ["compute per step", f"median {num(ms.get('median'))} ms, p90 {num(ms.get('p90'))} ms"],
        ["real-time factor", f"controller {num(d.get('realtime_factor'))}, whole loop "
                             f"{num(d.get('realtime_factor_with_plant'))}"],
    ]
    return table(["", ""], rows)


def _biped_pushes(d: dict) -> str:
    rows = [[num(ph.get("phase"), ".2f"), num(ph.get("positive", {}).get("force_N"), "+.0f"),
             num(ph.get("negative", {}).get("force_N"), "+.0f")] for ph in d.get("phases", [])]
    lo, hi = (d.get("range_N") or [None, None])[:2]
    head = (f"Pulses of {num(d.get('pulse_s'), 'g')} s on the torso after {num(d.get('settle_s'), 'g')} s of "
            f"walking, forces on a grid of {num(d.get('df_N'), 'g')} N; range {num(lo, '+.0f')} to "
            f"{num(hi, '+.0f')} N (paper: -32 to +18 N); T = {params_of(d).get('horizon')} s"
            f"{iterations_note(d)}.\n\n")
    return head + table(["phase of the cycle", "largest forward push [N]", "largest backward push [N]"], rows)


def _biped_starts(d: dict) -> str:
    p = params_of(d)
    head = (f"{d.get('walked')} of {d.get('trials')} starts walk {num(d.get('duration_s'), 'g')} s (seed "
            f"{d.get('seed')}, T = {p.get('horizon')} s, start-up {p.get('startup')}, backward steps "
            f"{'on' if p.get('backward_steps') else 'off'}); xi of the starts that fell [rad]: "
            f"{', '.join(num(x, '+.3f') for x in d.get('failed_xi_rad', [])) or 'none'}.\n\n")
    rows = [[r.get("index"), num(r.get("xi_rad"), "+.3f"), "walked" if r.get("walked") else "fell", r.get("steps"),
             ", ".join(f"{num(v, 'g')}" for v in (r.get("startup") or {}).get("kick", {}).values()) or "-",
             r.get("status")] for r in d.get("runs", [])]
    return head + table(["start", "xi [rad]", "", "steps", "kick (u_s, u_m, duration)", "status"], rows)


# ------------------------------------------------------------------ the README's rows
def _biped_run_row(d: dict) -> str:
    fell = "fell" if d.get("fell") else "no fall"
    return (f"{biped_plant(d)}, T = {params_of(d).get('horizon')} s{iterations_note(d)}, "
            f"{num(d.get('duration'), 'g')} s: {fell}, "
            f"{d.get('steps')} steps, {num(d.get('mean_speed'), '.2f')} m/s")


def _biped_starts_row(d: dict) -> str:
    p = params_of(d)
    plant = ", MuJoCo" if p.get("plant") == "mujoco" else ""
    torso = f", torso mass x{p['torso_mass_scale']:g}" if p.get("torso_mass_scale", 1.0) != 1.0 else ""
    return (f"T = {p.get('horizon')} s{iterations_note(d)}{plant}{torso}, seed {d.get('seed')}: {d.get('walked')} of "
            f"{d.get('trials')} walk "
            f"{num(d.get('duration_s'), 'g')} s (backward steps {'on' if p.get('backward_steps') else 'off'})")


def _biped_pushes_row(d: dict) -> str:
    lo, hi = (d.get("range_N") or [None, None])[:2]
    every = d.get("tolerated_everywhere_N") or [None, None]
    per = "; ".join(f"{num(ph.get('phase'), '.1f')}: {num((ph.get('contiguous_range_N') or [None])[0], '+.0f')}"
                    f" to {num((ph.get('contiguous_range_N') or [None, None])[1], '+.0f')}"
                    for ph in d.get("phases", []))
    return (f"T = {params_of(d).get('horizon')} s{iterations_note(d)}: "
            f"{num(lo, '+.0f')} N to {num(hi, '+.0f')} N; at every phase {num(every[0], '+.0f')} to "
            f"{num(every[1], '+.0f')} N; per phase of the cycle [N]: {per}")


#: the table of each biped kind on the page, from a result's data
PAGE_TABLES = {"biped-run": _biped_run, "biped-pushes": _biped_pushes, "biped-starts": _biped_starts}
#: what was measured, in one cell of the README's table, per biped kind
README_ROWS = {"biped-run": _biped_run_row, "biped-starts": _biped_starts_row, "biped-pushes": _biped_pushes_row}
