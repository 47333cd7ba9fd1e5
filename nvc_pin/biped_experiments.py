"""Closed-loop experiments on the three-link biped (Section V-B, Figs. 6-8).

* :func:`run_biped`: walk from standing at rest under NVC (Algorithm I, receding horizon),
  optional torso angular-velocity kicks (Fig. 7), a summary and a phase plot (Fig. 6b).
* :func:`biped_pushes`: torso force pulses of 0.02 s at phases of the gait cycle, with a
  bisection for the largest positive and negative force tolerated (Fig. 8).

The controller's model is the hybrid semi-implicit Euler map at ``ts`` (exact Jacobians
through impacts); the plant is the same hybrid system integrated with RK4 on ``substeps``
substeps per control period (events located inside each substep), so the loop has a
small model mismatch. A fall is the hip below 0.7 m or ``|theta_t|`` above 60 degrees.
"""

from __future__ import annotations

import itertools
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

from . import biped
from .controllers.nvc import NVC

FALL_HIP_HEIGHT = 0.7  # [m]
FALL_TORSO_ANGLE = np.deg2rad(60.0)  # [rad]


@dataclass
class BipedParams:
    """Controller and plant settings (Table II unless stated).

    Attributes:
        horizon: ``T`` [s]. Table II says 1.0; the default 0.7 is the smallest change that
            held a 300 s walk from rest here (measured 2026-12: T = 0.7 walked 300 s, 376
            steps; T = 1.0 fell backward after 143 s and 193 steps; same as DESIGN.md's
            prototype).
        ts: control period = model step [s].
        gamma: ``alpha_d = -gamma J`` [1/s]; R: NVC metric; k: backtracking factor.
        max_backtracks: line-search reductions.
        step_memory: start each line search one step above the last accepted ``beta``
            (:class:`~nvc_pin.controllers.nvc.NVC` option; ``False`` is Algorithm I).
        plant_scheme, plant_substeps: the simulated robot's integrator.
        u_max: motor limit [N m].
        native: the compiled hybrid loops (controller's model and plant) when they build;
            ``False`` is the pure-Python path (same numbers to rounding, slower).
        start_iterations: extra Algorithm I iterations on the plan at the initial state,
            before the first control step (gait initiation; 0 = none, the paper's loop).
    """

    horizon: float = 0.7
    ts: float = 0.01
    gamma: float = 0.1
    R: float = 0.1
    k: float = 0.5
    max_backtracks: int = 12
    step_memory: bool = False
    plant_scheme: str = "rk4"
    plant_substeps: int = 2
    u_max: float = 30.0
    native: bool = True
    start_iterations: int = 0


@dataclass
class BipedRun:
    """A closed-loop walk.

    Attributes:
        times (K+1,) [s]; states (K+1, 10) ours; controls (K, 2) [N m]; compute_times (K,) [s]
        of the controller (wall); cpu_times (K,) [s] of the controller (this process's CPU);
        plant_times (K,) [s] of the plant step (wall); loop_times (K,) [s] of each whole control
        period (controller + plant + bookkeeping, wall); contact_forces (K, 3) [N] stance force
        at the start of each period; impacts: list of ``(t [s], stance toe x [m] after the
        impact)``; status; wall_time / cpu_time [s]: the whole loop, wall and process CPU.
    """

    params: BipedParams
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    compute_times: np.ndarray
    contact_forces: np.ndarray
    cpu_times: np.ndarray | None = None
    impacts: list = field(default_factory=list)
    kicks: list = field(default_factory=list)
    status: str = "completed"
    wall_time: float = 0.0
    cpu_time: float = 0.0
    plant_times: np.ndarray | None = None
    loop_times: np.ndarray | None = None

    @property
    def fell(self) -> bool:
        return self.status.startswith("fell") or self.status.startswith("diverged")

    def paper_states(self) -> np.ndarray:
        """States in the paper's coordinates (K+1, 10)."""
        return biped.to_paper(self.states)


class BipedLoop:
    """Controller + plant + bookkeeping, steppable (pushes restore and replay from a snapshot)."""

    def __init__(self, params: BipedParams | None = None):
        self.params = p = params or BipedParams()
        self.robot = biped.make_robot(u_max=p.u_max)
        model = biped.make_discretization(self.robot, p.ts, native=p.native)
        self.problem = biped.make_problem(self.robot, horizon=p.horizon, dt=p.ts, discretization=model)
        self.controller = NVC(
            self.problem, R=p.R, gamma=p.gamma, k=p.k, max_backtracks=p.max_backtracks, step_memory=p.step_memory
        )
        self.plant = biped.make_discretization(
            self.robot, p.ts, scheme=p.plant_scheme, substeps=p.plant_substeps, native=p.native
        )
        self.plant.record_contact_force = True
        self._guard = self.plant.system.guard

    def snapshot(self, x: np.ndarray) -> dict:
        """What a replay needs: the state and the controller's plan."""
        c = self.controller
        return {"x": x.copy(), "plan": c.plan.copy(), "started": c._started}

    def restore(self, snap: dict) -> np.ndarray:
        c = self.controller
        c.plan = snap["plan"].copy()
        c._started = snap["started"]
        return snap["x"].copy()

    def set_push(self, force_x: float | None) -> None:
        """A horizontal force [N] on the torso's mass (0.5 m above the hip), or ``None``."""
        if force_x is None:
            self.plant.system.stance.tau_ext = None
            return
        F = float(force_x)

        def tau_ext(q):  # J^T F of the torso mass point x = x_hip + 0.5 sin(q3)
            t = np.zeros(5)
            t[0] = F
            t[4] = 0.5 * np.cos(q[4]) * F
            return t

        self.plant.system.stance.tau_ext = tau_ext

    def fall_reason(self, x: np.ndarray) -> str | None:
        if not np.all(np.isfinite(x)):
            return "diverged: non-finite state"
        if x[1] < FALL_HIP_HEIGHT:
            return f"fell: hip height {x[1]:.3f} m < {FALL_HIP_HEIGHT} m"
        if abs(x[4]) > FALL_TORSO_ANGLE:
            return f"fell: |theta_t| = {np.degrees(abs(x[4])):.1f} deg > 60 deg"
        return None

    def warm_start(self, x: np.ndarray, iterations: int) -> int:
        """Improve the plan at ``x`` with up to ``iterations`` Algorithm I iterations before the
        first control step; returns how many decreased the cost (stops at the first that does not)."""
        c = self.controller
        x0 = self.problem.check_x0(x)
        accepted = 0
        for _ in range(iterations):
            U, info = c.improve(x0, c.plan.copy())
            if not info.accepted:
                break
            c.plan = np.clip(U, c.u_min, c.u_max)
            accepted += 1
        return accepted

    def advance(self, x: np.ndarray, t: float):
        """One control period: ``(x_next, u, compute [s], contact force (3,), impact times [s])``.
        The first period starts with :meth:`warm_start` when ``params.start_iterations > 0``
        (its time counts in that period's compute time)."""
        t0, c0 = time.perf_counter(), time.process_time()
        if self.params.start_iterations and not self.controller._started:
            self.warm_start(x, self.params.start_iterations)
        u = self.controller(t, x)
        dt_c = time.perf_counter() - t0
        self.last_cpu = time.process_time() - c0
        t1 = time.perf_counter()
        self.plant.events = []
        xn = self.plant.step(x, u)
        self.last_plant = time.perf_counter() - t1  # [s] wall
        imps = [t + s for _, s in self.plant.events]
        return xn, u, dt_c, self.plant.contact_force.copy(), imps

    def stance_toe_x(self, x: np.ndarray) -> float:
        return float(self._guard.feet(x[:5])[1][0])


def run_biped(
    duration: float,
    torso_kick: float | None = None,
    every: float | None = None,
    params: BipedParams | None = None,
    x0: np.ndarray | None = None,
    progress: bool = True,
    out_prefix: str | None = None,
    stop_on_fall: bool = True,
) -> tuple[BipedRun, dict]:
    """Walk from standing at rest for ``duration`` [s].

    Args:
        duration: simulated time [s].
        torso_kick: torso angular-velocity jump [rad/s] (paper Fig. 7: -0.15), applied at
            ``every, 2 every, ...`` [s].
        params: controller/plant settings.
        x0: initial state (ours); default :func:`nvc_pin.biped.standing_state`.
        progress: print a progress line every 10 s of simulated time.
        out_prefix: if given, write ``<prefix>.json`` (summary) and ``<prefix>_phase.png``.
        stop_on_fall: stop at the first fall.

    Returns:
        ``(run, summary)``; see :func:`summarize` for the summary's keys.
    """
    loop = BipedLoop(params)
    p = loop.params
    x = biped.standing_state() if x0 is None else np.asarray(x0, float).copy()
    steps = round(duration / p.ts)
    X = np.zeros((steps + 1, 10))
    U = np.zeros((steps, 2))
    C = np.zeros(steps)
    Ccpu = np.zeros(steps)
    Cplant = np.zeros(steps)
    Cloop = np.zeros(steps)
    Fc = np.zeros((steps, 3))
    X[0] = x
    impacts, kicks = [], []
    status = "completed"
    next_kick = every if (torso_kick and every) else None
    wall0, cpu0 = time.perf_counter(), time.process_time()
    done = 0
    t_prev = wall0
    for i in range(steps):
        t = i * p.ts
        if next_kick is not None and t + 1e-9 >= next_kick:
            x = x.copy()
            x[9] += torso_kick
            kicks.append(t)
            next_kick += every
        x, U[i], C[i], Fc[i], imps = loop.advance(x, t)
        Ccpu[i] = loop.last_cpu
        Cplant[i] = loop.last_plant
        for ti in imps:
            impacts.append((ti, loop.stance_toe_x(x)))
        X[i + 1] = x
        done = i + 1
        reason = loop.fall_reason(x)
        t_now = time.perf_counter()
        Cloop[i], t_prev = t_now - t_prev, t_now
        if reason is not None:
            status = f"{reason} at t = {t + p.ts:.2f} s"
            if stop_on_fall:
                break
        if progress and (i + 1) % round(10.0 / p.ts) == 0:
            print(
                f"  t = {t + p.ts:6.1f} s  hip x = {x[0]:7.2f} m  steps = {len(impacts):4d}  "
                f"median compute = {1e3 * np.median(C[: i + 1]):.2f} ms",
                flush=True,
            )
    run = BipedRun(
        params=p,
        times=np.arange(done + 1) * p.ts,
        states=X[: done + 1],
        controls=U[:done],
        compute_times=C[:done],
        cpu_times=Ccpu[:done],
        contact_forces=Fc[:done],
        impacts=impacts,
        kicks=kicks,
        status=status,
        wall_time=time.perf_counter() - wall0,
        cpu_time=time.process_time() - cpu0,
        plant_times=Cplant[:done],
        loop_times=Cloop[:done],
    )
    summary = summarize(run)
    if out_prefix:
        summary["phase_plot"] = plot_phases(run, f"{out_prefix}_phase.png")
        with open(f"{out_prefix}.json", "w", encoding="utf-8") as fh:
            json.dump(summary, fh, indent=2)
    return run, summary


def _stats(a) -> dict:
    a = np.asarray(a, float)
    if a.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
        "n": int(a.size),
    }


def _window_speeds(t: np.ndarray, x: np.ndarray, window: float) -> dict:
    """Mean hip speed [m/s] over consecutive windows of ``window`` [s] (steady progress)."""
    n = int(t[-1] // window) if t.size else 0
    if n == 0:
        return {"window_s": window, "min": float("nan"), "max": float("nan"), "speeds": []}
    idx = [int(np.searchsorted(t, j * window - 1e-9)) for j in range(n + 1)]
    v = [float((x[b] - x[a]) / window) for a, b in itertools.pairwise(idx)]
    return {"window_s": window, "min": min(v), "max": max(v), "speeds": v}


def _cpu_stats(c) -> dict | None:
    if c is None or c.size == 0:
        return None
    c = c * 1e3
    return {"median": float(np.median(c)), "p90": float(np.percentile(c, 90)), "max": float(c.max())}


def summarize(run: BipedRun) -> dict:
    """JSON-ready figures of a walk.

    ``steps`` counts touchdowns; step length = advance of the stance toe [m] and step time =
    time between touchdowns [s], both over every step after the first (gait initiation).
    ``mean_speed`` = hip distance / duration [m/s]; ``steady_speed`` over the second half.
    ``compute_ms_per_step`` / ``realtime_factor`` use wall time of the controller update (they
    include time the OS gave to other processes); ``cpu_ms_per_step`` / ``realtime_factor_cpu``
    use this process's CPU time, the better figure on a shared machine;
    ``realtime_factor_with_plant`` / ``realtime_factor_cpu_with_plant`` are the whole closed
    loop (controller + plant + bookkeeping) in wall and CPU time, and ``plant_ms_per_step`` /
    ``loop_ms_per_step`` the plant's and the whole period's wall time per control step.
    The contact statistics are over the stance force at the start of each control period.
    """
    p = run.params
    duration = float(run.times[-1])
    t_imp = np.array([t for t, _ in run.impacts])
    x_toe = np.array([0.0] + [xt for _, xt in run.impacts])
    lengths = np.diff(x_toe)[1:]
    step_times = np.diff(t_imp)
    c_ms = run.compute_times * 1e3
    fz, fx = run.contact_forces[:, 2], run.contact_forces[:, 0]
    pos = fz > 1e-9
    half = len(run.times) // 2
    t_half = run.times[-1] - run.times[half]
    total_compute = float(run.compute_times.sum())
    return {
        "status": run.status,
        "fell": run.fell,
        "duration": duration,
        "params": {k: getattr(p, k) for k in p.__dataclass_fields__},
        "steps": len(run.impacts),
        "distance": float(run.states[-1, 0] - run.states[0, 0]),
        "mean_speed": float((run.states[-1, 0] - run.states[0, 0]) / duration) if duration > 0 else 0.0,
        "steady_speed": float((run.states[-1, 0] - run.states[half, 0]) / t_half) if t_half > 0 else 0.0,
        "step_length": _stats(lengths),
        "step_time": _stats(step_times[1:] if step_times.size > 1 else []),
        "first_touchdown_time": float(t_imp[0]) if t_imp.size else None,
        "compute_ms_per_step": {
            "median": float(np.median(c_ms)) if c_ms.size else float("nan"),
            "p90": float(np.percentile(c_ms, 90)) if c_ms.size else float("nan"),
            "max": float(c_ms.max()) if c_ms.size else float("nan"),
        },
        "realtime_factor": float(duration / total_compute) if total_compute > 0 else float("inf"),
        "cpu_ms_per_step": _cpu_stats(run.cpu_times),
        "realtime_factor_cpu": (
            float(duration / run.cpu_times.sum()) if run.cpu_times is not None and run.cpu_times.sum() > 0 else None
        ),
        "realtime_factor_with_plant": float(duration / run.wall_time) if run.wall_time > 0 else float("inf"),
        "realtime_factor_cpu_with_plant": float(duration / run.cpu_time) if run.cpu_time > 0 else None,
        "plant_ms_per_step": _cpu_stats(run.plant_times),
        "loop_ms_per_step": _cpu_stats(run.loop_times),
        "speed_per_window": _window_speeds(run.times, run.states[:, 0], 30.0),
        "min_hip_height": float(run.states[:, 1].min()),
        "max_abs_torso_deg": float(np.degrees(np.abs(run.states[:, 4]).max())),
        "contact": {
            "normal_force_N": _stats(fz),
            "fraction_normal_negative": float(np.mean(fz < 0.0)) if fz.size else float("nan"),
            "max_friction_ratio": float(np.max(np.abs(fx[pos]) / fz[pos])) if pos.any() else float("nan"),
            "p99_friction_ratio": float(np.percentile(np.abs(fx[pos]) / fz[pos], 99)) if pos.any() else float("nan"),
        },
        "kicks": len(run.kicks),
        "saturated_fraction": float(np.mean(np.abs(run.controls) >= p.u_max - 1e-9)) if run.controls.size else 0.0,
    }


def plot_phases(run: BipedRun, path: str) -> list[str]:
    """Fig. 6b: phase portraits of ``theta_s``, ``theta_m``, ``theta_t`` for the first 5 s
    (gait initiation) and from 10 s to the end; writes ``<path>`` and ``<path>`` with
    ``_steady`` before the extension. Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import plot_phase

    P = run.paper_states()
    t = run.times
    labels = ["theta_s (stance leg)", "theta_m (swing leg)", "theta_t (torso)"]
    out = []
    first = t <= 5.0
    out.append(plot_phase(t[first], P[first, :3], P[first, 5:8], labels, path, title="gait initiation, 0-5 s"))
    late = t >= 10.0
    if late.sum() > 2:
        root, ext = os.path.splitext(path)
        out.append(
            plot_phase(t[late], P[late, :3], P[late, 5:8], labels, f"{root}_steady{ext}", title=f"10 s - {t[-1]:.0f} s")
        )
    return out


# ---------------------------------------------------------------------- Fig. 8: pushes
def _walk_to_cycle(loop: BipedLoop, settle: float):
    """Walk from rest past ``settle`` [s] and two more touchdowns; return the snapshot right
    after the last one, its time [s], and the last step time [s] (the cycle period)."""
    p = loop.params
    x = biped.standing_state()
    t_imp = []
    i = 0
    while True:
        t = i * p.ts
        x, _, _, _, imps = loop.advance(x, t)
        i += 1
        t_imp.extend(imps)
        reason = loop.fall_reason(x)
        if reason is not None:
            raise RuntimeError(f"the nominal walk {reason} at t = {i * p.ts:.2f} s before the pushes")
        after = [ti for ti in t_imp if ti >= settle]
        if len(after) >= 2 and imps:
            return loop.snapshot(x), i * p.ts, after[-1] - after[-2]
        if t > settle + 30.0:
            raise RuntimeError("no steady gait: fewer than two touchdowns after the settling time")


def push_trial(
    loop: BipedLoop,
    snap: dict,
    t0: float,
    delay: float,
    force: float,
    pulse: float = 0.02,
    recover: float = 4.0,
    stats: dict | None = None,
) -> bool:
    """Replay from ``snap`` (time ``t0``), push the torso with ``force`` [N] for ``pulse`` [s]
    starting ``delay`` [s] later; ``True`` when no fall happens within ``recover`` [s] after.
    ``stats`` (if given) receives the smallest stance normal force [N] and the largest friction
    ratio of the trial: what the push asks of the ground (the model holds the foot)."""
    p = loop.params
    x = loop.restore(snap)
    k_on = round(delay / p.ts)
    k_off = k_on + max(1, round(pulse / p.ts))
    k_end = k_off + round(recover / p.ts)
    fz_min, ratio = np.inf, 0.0
    try:
        for k in range(k_end):
            loop.set_push(force if k_on <= k < k_off else None)
            x, _, _, f, _ = loop.advance(x, t0 + k * p.ts)
            fz_min = min(fz_min, f[2])
            if f[2] > 1e-9:
                ratio = max(ratio, abs(f[0]) / f[2])
            if loop.fall_reason(x) is not None:
                return False
    finally:
        loop.set_push(None)
        if stats is not None:
            stats.update(min_normal_force_N=float(fz_min), max_friction_ratio=float(ratio))
    return True


def _largest_tolerated(trial, sign: float, f_max: float, tol: float) -> tuple[float, int, bool, dict]:
    """Bisection on ``|F|`` in ``[0, f_max]``: ``(largest tolerated, trials, capped, its ground stats)``."""
    n = 1
    st: dict = {}
    if trial(sign * f_max, st):
        return f_max, n, True, st
    lo, hi, best = 0.0, f_max, {}
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        n += 1
        st = {}
        if trial(sign * mid, st):
            lo, best = mid, st
        else:
            hi = mid
    return lo, n, False, best


def _phase_worker(args):
    params, snap, t0, delay, f_max, tol, pulse, recover = args
    loop = BipedLoop(params)
    out = {}
    for name, sign in (("positive", 1.0), ("negative", -1.0)):
        f, n, capped, st = _largest_tolerated(
            lambda F, st: push_trial(loop, snap, t0, delay, F, pulse, recover, st), sign, f_max, tol
        )
        out[name] = {"force_N": sign * f, "trials": n, "capped": capped, "ground": st}
    return out


def biped_pushes(
    params: BipedParams | None = None,
    phases: int = 10,
    settle: float = 20.0,
    f_max: float = 300.0,
    tol: float = 2.0,
    pulse: float = 0.02,
    recover: float = 4.0,
    workers: int = 1,
    json_path: str | None = None,
    plot_path: str | None = None,
    progress: bool = True,
) -> dict:
    """Fig. 8: the largest horizontal torso force tolerated at ``phases`` phases of a step.

    The robot walks from rest past ``settle`` [s]; the cycle is the step that starts at the
    next touchdown (the model is symmetric under relabelling, so one step is one cycle in
    stance/swing coordinates). For each phase ``j / phases`` a pulse of ``pulse`` [s] (paper:
    0.02 s) pushes the torso mass forward (+) or backward (-), and a bisection to ``tol`` [N]
    finds the largest ``|F|`` <= ``f_max`` with no fall within ``recover`` [s].

    Returns a JSON-ready dict (also written to ``json_path``); ``plot_path`` gets the figure.
    """
    loop = BipedLoop(params)
    snap, t0, period = _walk_to_cycle(loop, settle)
    if not push_trial(loop, snap, t0, 0.0, 0.0, pulse + recover, 0.0):
        raise RuntimeError("the nominal walk (zero push) falls during the recovery window")
    jobs = [(loop.params, snap, t0, period * j / phases, f_max, tol, pulse, recover) for j in range(phases)]
    t_wall = time.perf_counter()
    if workers > 1:
        from multiprocessing import Pool

        with Pool(workers) as pool:
            results = pool.map(_phase_worker, jobs)
    else:
        results = []
        for j, job in enumerate(jobs):
            results.append(_phase_worker(job))
            if progress:
                r = results[-1]
                print(
                    f"  phase {j / phases:.2f}: +{r['positive']['force_N']:.1f} N / {r['negative']['force_N']:.1f} N",
                    flush=True,
                )
    out = {
        "params": {k: getattr(loop.params, k) for k in loop.params.__dataclass_fields__},
        "settle_s": settle,
        "cycle_start_s": t0,
        "cycle_period_s": period,
        "pulse_s": pulse,
        "recover_s": recover,
        "f_max_N": f_max,
        "tol_N": tol,
        "phases": [{"phase": j / phases, "delay_s": jobs[j][3], **results[j]} for j in range(phases)],
        "wall_time_s": time.perf_counter() - t_wall,
    }
    pos = [r["positive"]["force_N"] for r in results]
    neg = [r["negative"]["force_N"] for r in results]
    out["range_N"] = [float(min(neg)), float(max(pos))]
    out["min_tolerated_N"] = {"positive": float(min(pos)), "negative": float(max(neg))}
    if json_path:
        with open(json_path, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    if plot_path:
        out["plot"] = plot_pushes(out, plot_path)
    return out


def plot_pushes(result: dict, path: str) -> str:
    """Fig. 8 style: tolerated positive (blue) and negative (orange) force over the phase."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    ph = np.array([r["phase"] for r in result["phases"]])
    pos = np.array([r["positive"]["force_N"] for r in result["phases"]])
    neg = np.array([r["negative"]["force_N"] for r in result["phases"]])
    fig = Figure(figsize=(6.5, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.fill_between(ph, 0, pos, color="tab:blue", alpha=0.4, label="largest positive (forward) push")
    ax.fill_between(ph, neg, 0, color="tab:orange", alpha=0.4, label="largest negative (backward) push")
    capped = [r["positive"]["capped"] or r["negative"]["capped"] for r in result["phases"]]
    if any(capped):
        ax.axhline(result["f_max_N"], color="0.4", ls="--", lw=0.8, label="search limit")
        ax.axhline(-result["f_max_N"], color="0.4", ls="--", lw=0.8)
    ax.plot(ph, pos, "o-", color="tab:blue", ms=3)
    ax.plot(ph, neg, "o-", color="tab:orange", ms=3)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("phase of the step (0 = touchdown)")
    ax.set_ylabel("torso force tolerated [N]")
    ax.set_title(f"{result['pulse_s']:.2f} s torso pushes, period {result['cycle_period_s']:.2f} s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


# ---------------------------------------------------------------------- robustness
def perturbed_standing_state(seed: int, scale: float = 1.0) -> np.ndarray:
    """Standing at rest, slightly perturbed: torso angle ~ N(0, 0.02 scale) [rad], leg and torso
    rates ~ N(0, 0.05 scale) [rad/s]; the hip stays on the stance leg (toe at the origin)."""
    rng = np.random.default_rng(seed)
    x = biped.standing_state()
    x[4] = rng.normal(0.0, 0.02 * scale)
    x[7:10] = rng.normal(0.0, 0.05 * scale, 3)
    q1, v1 = x[2], x[7]
    x[0], x[1] = np.sin(q1), np.cos(q1)
    x[5], x[6] = np.cos(q1) * v1, -np.sin(q1) * v1
    return x


def robustness(
    duration: float, seeds, params: BipedParams | None = None, scale: float = 1.0, progress: bool = False
) -> dict:
    """How many perturbed starts (:func:`perturbed_standing_state` with ``scale``) walk
    ``duration`` [s] without a fall."""
    runs = []
    for seed in seeds:
        _, s = run_biped(duration, params=params, x0=perturbed_standing_state(seed, scale), progress=False)
        runs.append(
            {
                "seed": int(seed),
                "fell": s["fell"],
                "status": s["status"],
                "steps": s["steps"],
                "distance": s["distance"],
            }
        )
        if progress:
            print(f"  seed {seed}: {s['status']}, {s['steps']} steps, {s['distance']:.1f} m", flush=True)
    return {
        "duration": duration,
        "survived": sum(not r["fell"] for r in runs),
        "runs": runs,
        "params": {k: getattr(params or BipedParams(), k) for k in BipedParams.__dataclass_fields__},
    }
