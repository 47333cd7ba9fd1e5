"""The push map of the walking biped (Fig. 8): a grid over gait phase x torso force, every cell simulated.

The robot walks from rest past ``settle`` [s] and two more touchdowns; the snapshot right after
the last one (state and plan) starts every cell, and its step time is the cycle period (the model
is symmetric under relabelling, so one step is one cycle in stance/swing coordinates). A cell
``(phase, F)`` replays from the snapshot, waits ``phase * period``, pushes the torso's mass point
horizontally with ``F`` [N] for ``pulse`` [s] (paper: 0.02 s) and counts as tolerated when no fall
(:func:`~nvc_pin.systems.biped.startup.fall_reason`) happens within ``recover`` [s] after the push.

The push runs on the compiled plant step: its generalized force ``J(q)^T F`` (the torso mass
point's Jacobian) is evaluated at the start of each control period and held over it, as the motor
torques are (:meth:`~nvc_pin.experiments.biped.loop.BipedLoop.push`, ``held=True``). Holding it
differs from re-evaluating ``J`` at every dynamics call by the change of ``cos(theta_t)`` within
one period (tested: the states of a held and a continuously evaluated push agree to ~1e-4).

The force axis covers both signs in steps of ``df`` [N] and grows block by block, each sign on
its own, until ``stop_after`` consecutive force columns are not tolerated at any phase (or
``f_limit``). Cells run through :func:`~nvc_pin.experiments.parallel.parallel_map`.
"""

from __future__ import annotations

import os
import time
from functools import partial

import numpy as np

from ...exceptions import InvalidParameter
from ..common import write_json
from ..parallel import parallel_map


class _Cycle:
    """The stop predicate of :func:`walk_to_cycle`: two touchdowns after ``settle`` [s]."""

    def __init__(self, plant, ts: float, settle: float):
        self.plant, self.ts, self.settle = plant, ts, settle
        self.steps, self.after = 0, []

    def __call__(self, t: float, x: np.ndarray) -> str | None:
        t_start = self.steps * self.ts
        self.steps += 1
        imps = [t_start + s for s in self.plant.touchdowns()]
        self.after.extend(ti for ti in imps if ti >= self.settle)
        return "in the cycle" if len(self.after) >= 2 and imps else None


def walk_to_cycle(loop, settle: float):
    """Walk from rest past ``settle`` [s] and two more touchdowns: ``(snapshot, time [s], period [s])``
    with the snapshot right after the last touchdown and the period the last step time."""
    from ...systems.biped import model as biped

    p = loop.params
    cycle = _Cycle(loop.plant, p.ts, settle)
    run = loop.run(biped.standing_state(), settle + 30.0 + p.ts, stop=cycle)
    if not run.reason.startswith("in the cycle"):
        if run.diverged:
            raise RuntimeError(f"the nominal walk ended before the pushes: {run.status_text}")
        raise RuntimeError("no steady gait: fewer than two touchdowns after the settling time")
    return loop.snapshot(run.states[-1]), cycle.steps * p.ts, cycle.after[-1] - cycle.after[-2]


def push_trial(loop, snap: dict, t0: float, delay: float, force: float, pulse: float = 0.02,
               recover: float = 4.0, stats: dict | None = None, held: bool = True) -> bool:
    """Replay from ``snap`` (time ``t0`` [s]), push the torso with ``force`` [N] for ``pulse`` [s]
    starting ``delay`` [s] later; ``True`` when no fall happens within ``recover`` [s] after.

    ``stats`` (if given) receives the smallest stance normal force [N], the largest friction
    ratio of the trial (what the push asks of the ground: the model holds the foot) and the
    final state. ``held``: see :meth:`~nvc_pin.experiments.biped.loop.BipedLoop.push`.
    """
    p = loop.params
    x = loop.restore(snap)
    k_on = round(delay / p.ts)
    k_off = k_on + max(1, round(pulse / p.ts))
    k_end = k_off + round(recover / p.ts)
    push = loop.push(force, held)

    def external(t: float, x: np.ndarray):
        return push(x) if k_on <= round((t - t0) / p.ts) < k_off else None

    run = loop.run(x, k_end * p.ts, external_force=external, start_time=t0)
    if stats is not None:
        f = run.contact_forces
        pos = f[:, 2] > 1e-9
        ratio = float(np.max(np.abs(f[pos, 0]) / f[pos, 2])) if pos.any() else 0.0
        stats.update(min_normal_force_N=float(np.min(f[:, 2], initial=np.inf)), max_friction_ratio=ratio,
                     final_state=run.states[-1].tolist())
    return not run.diverged


def _cell(item, params, snap, t0, pulse, recover):
    """One cell ``(phase index, force [N], delay [s])`` on a fresh loop: tolerated, ground figures."""
    from .walk import BipedLoop

    j, force, delay = item
    loop = BipedLoop(params)
    st: dict = {}
    ok = push_trial(loop, snap, t0, delay, force, pulse, recover, st)
    st.pop("final_state", None)
    return {"phase_index": int(j), "force_N": float(force), "tolerated": bool(ok), "compiled": loop.plant.uses_native,
            **st}


def biped_push_map(params=None, phases: int = 10, df: float = 50.0, block: int = 4, stop_after: int = 2,
                   f_limit: float = 3000.0, settle: float = 20.0, pulse: float = 0.02, recover: float = 4.0,
                   jobs: int = 1, json_path: str | None = None, plot_path: str | None = None,
                   progress: bool = True) -> dict:
    """Fig. 8 as a map: tolerated or not at each ``(phase, F)`` of a grid.

    Args:
        params: :class:`~nvc_pin.experiments.biped.walk.BipedParams` (default Table II; hybrid plant).
        phases: phases ``j / phases`` of the cycle, ``j = 0 .. phases - 1`` (0 = touchdown).
        df: force step [N]; the axis is ``+-df, +-2 df, ...`` and ``0``.
        block: force columns added per sign and round.
        stop_after: a sign stops after this many consecutive columns tolerated at no phase.
        f_limit: largest ``|F|`` simulated [N].
        settle: walk this long before the cycle [s]; pulse, recover: [s] (see the module).
        jobs: parallel workers.
        json_path, plot_path: where to write the result and the image.

    Returns:
        JSON-ready: every cell (``cells``), and per phase (``phases``) the contiguous tolerated
        range around 0 (``contiguous_range_N``: the most negative and most positive force such
        that every cell between is tolerated; also as ``negative`` / ``positive``), the extreme
        tolerated force of each sign and the tolerated cells outside the contiguous range;
        ``range_N``: the widest contiguous range over the phases; ``tolerated_everywhere_N``:
        the range tolerated at every phase.

    Raises:
        InvalidParameter: a setting out of range or a plant that is not ``"hybrid"``.
    """
    from .walk import BipedLoop, BipedParams

    params = params or BipedParams()
    _check_map_settings(params, phases, df, f_limit, pulse, recover, block, stop_after)
    t_wall = time.perf_counter()
    loop = BipedLoop(params)
    snap, t0, period = walk_to_cycle(loop, settle)
    delays = [period * j / phases for j in range(phases)]
    run = partial(_cell, params=params, snap=snap, t0=t0, pulse=pulse, recover=recover)
    cells = _nominal_cells(run, delays, jobs, progress)
    done = {+1: 0, -1: 0}  # columns simulated per sign
    open_signs = [+1, -1]
    while open_signs:
        items = []
        for sign in open_signs:
            for n in range(done[sign] + 1, done[sign] + block + 1):
                if n * df <= f_limit + 1e-9:
                    items += [(j, sign * n * df, delays[j]) for j in range(phases)]
        if not items:
            break
        cells += parallel_map(run, items, jobs=jobs, desc=f"push map {len(items)} cells", progress=progress)
        for sign in open_signs:
            done[sign] = min(done[sign] + block, int(np.floor(f_limit / df + 1e-9)))
        open_signs = [sign for sign in open_signs if _still_open(cells, sign, done[sign], df, f_limit, stop_after)]
    out = _summarize(cells, phases, delays, period, params, df, pulse, recover, settle, t0)
    out["wall_time_s"] = time.perf_counter() - t_wall
    if plot_path:
        out["plot"] = plot_push_map(out, plot_path)
    write_json(json_path, out)
    return out


def _nominal_cells(run, delays, jobs: int, progress: bool) -> list[dict]:
    """The cells without a push, one per phase; every one must be tolerated."""
    cells = parallel_map(run, [(j, 0.0, d) for j, d in enumerate(delays)], jobs=jobs, desc="push map F=0",
                         progress=progress)
    if not all(c["tolerated"] for c in cells):
        raise RuntimeError("the nominal walk (no push) falls during the recovery window")
    return cells


def _check_map_settings(params, phases, df, f_limit, pulse, recover, block, stop_after) -> None:
    """:func:`biped_push_map`'s settings, checked (:class:`InvalidParameter` otherwise)."""
    if params.plant != "hybrid":
        raise InvalidParameter("plant", params.plant, "'hybrid' for the push map")
    if int(phases) != phases or phases < 1:
        raise InvalidParameter("phases", phases, "an integer >= 1")
    for name, value in (("df", df), ("f_limit", f_limit), ("pulse", pulse), ("recover", recover)):
        if not (np.isfinite(value) and value > 0):
            raise InvalidParameter(name, value, "a finite number > 0")
    if int(block) != block or block < 1 or int(stop_after) != stop_after or stop_after < 1:
        raise InvalidParameter("block / stop_after", (block, stop_after), "integers >= 1")


def _still_open(cells, sign: int, done: int, df: float, f_limit: float, stop_after: int) -> bool:
    """Whether the forces of ``sign`` go on: fewer than ``stop_after`` columns at the end of the
    ``done`` simulated ones are tolerated at no phase, and ``f_limit`` is not reached."""
    cols = list(range(1, done + 1))
    tol = {n: any(c["tolerated"] for c in cells if np.isclose(c["force_N"], sign * n * df)) for n in cols}
    empty_tail = 0
    for n in reversed(cols):
        if tol[n]:
            break
        empty_tail += 1
    return empty_tail < stop_after and done * df < f_limit - 1e-9


def _summarize(cells, phases, delays, period, params, df, pulse, recover, settle, t0) -> dict:
    per_phase = []
    for j in range(phases):
        mine = {round(c["force_N"] / df): c["tolerated"] for c in cells if c["phase_index"] == j}
        hi = 0
        while mine.get(hi + 1, False):
            hi += 1
        lo = 0
        while mine.get(lo - 1, False):
            lo -= 1
        pos = [n for n, ok in mine.items() if ok and n > 0]
        neg = [n for n, ok in mine.items() if ok and n < 0]
        per_phase.append({
            "phase": j / phases, "delay_s": delays[j],
            "contiguous_range_N": [lo * df, hi * df],
            "positive": {"force_N": hi * df}, "negative": {"force_N": lo * df},
            "largest_tolerated_N": {"positive": max(pos) * df if pos else 0.0, "negative": min(neg) * df if neg else 0.0},
            "isolated_tolerated_N": sorted(n * df for n, ok in mine.items() if ok and not lo <= n <= hi),
        })
    ranges = np.array([r["contiguous_range_N"] for r in per_phase])
    return {
        "params": params.record(), "settle_s": settle, "cycle_start_s": t0, "cycle_period_s": period,
        "pulse_s": pulse, "recover_s": recover, "df_N": df, "n_phases": phases,
        "push_model": "J(q)^T F held over each control period, compiled plant step",
        "compiled": all(c["compiled"] for c in cells),
        "cells": sorted(cells, key=lambda c: (c["phase_index"], c["force_N"])),
        "phases": per_phase,
        "range_N": [float(ranges[:, 0].min()), float(ranges[:, 1].max())],
        "tolerated_everywhere_N": [float(ranges[:, 0].max()), float(ranges[:, 1].min())],
        "simulated_cells": len(cells),
    }


def plot_push_map(result: dict, path: str) -> str:
    """The map as an image: one cell per simulated ``(phase, F)``, tolerated (green) or not (red);
    a cell that was not simulated stays white."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    df, phases = result["df_N"], result["n_phases"]
    cells = result["cells"]
    n = np.array([round(c["force_N"] / df) for c in cells])
    lo, hi = int(n.min()), int(n.max())
    img = np.full((hi - lo + 1, phases), np.nan)
    for c, k in zip(cells, n):
        img[k - lo, c["phase_index"]] = 1.0 if c["tolerated"] else 0.0
    fig = Figure(figsize=(6.5, 6.0), layout="constrained")
    ax = fig.subplots()
    edges_x = np.arange(phases + 1) / phases
    edges_y = (np.arange(lo, hi + 2) - 0.5) * df
    ax.pcolormesh(edges_x, edges_y, np.ma.masked_invalid(img), cmap=ListedColormap(["tab:red", "tab:green"]),
                  vmin=0, vmax=1, edgecolors="w", linewidth=0.3)
    for r in result["phases"]:
        x = [r["phase"], r["phase"] + 1.0 / phases]
        ax.plot(x, [r["contiguous_range_N"][1] + df / 2] * 2, "k-", lw=1.2)
        ax.plot(x, [r["contiguous_range_N"][0] - df / 2] * 2, "k-", lw=1.2)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("phase of the step (0 = touchdown)")
    ax.set_ylabel("horizontal torso force [N] (+ forward)")
    ax.set_title(f"{result['pulse_s']:.2f} s torso pushes, period {result['cycle_period_s']:.2f} s: "
                 f"green tolerated, red fell within {result['recover_s']:g} s\n"
                 f"{result['simulated_cells']} cells; black: contiguous tolerated range", fontsize=9)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    return path
