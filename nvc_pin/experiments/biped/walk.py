"""Closed-loop walks of the three-link biped (Section V-B, Figs. 6-7).

* :class:`BipedParams`: Table II (``T = 1.0 s``, ``ts = 0.01 s``, ``Q``, ``x_d``, ``|u| <= 30``,
  ``gamma = 0.1``, ``R = 0.1``, ``k = 0.5``) and the plant's settings.
* :class:`BipedLoop`: controller + plant + bookkeeping, steppable (the push map replays from a
  snapshot).
* :func:`run_biped`: walk from standing at rest, optional torso angular-velocity kicks (Fig. 7),
  a summary and a phase plot (Fig. 6b).

The controller's model is the hybrid semi-implicit Euler map at ``ts`` (exact Jacobians through
impacts). The plant (``BipedParams.plant``) is either the same hybrid system integrated with RK4
on ``plant_substeps`` substeps per period (``"hybrid"``, events located inside each substep), or
MuJoCo on the biped's URDF with soft point-foot contacts (``"mujoco"``,
:class:`~nvc_pin.sim.plants.mujoco_biped.MujocoBipedPlant`); ``torso_mass_scale`` changes the
plant's torso, never the controller's model. A fall is
:func:`~nvc_pin.systems.biped.startup.fall_reason`: the hip below 0.7 m or ``|theta_t|`` above 60 degrees.
The push map and the standing-start experiment live in :mod:`nvc_pin.experiments.biped.pushes`
and :mod:`nvc_pin.experiments.biped.starts`.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ...control.nvc import NVC
from ...exceptions import InvalidParameter
from ...sim.plants.mujoco_biped import FootContact
from ...systems.biped import model as biped
from ...systems.biped.startup import (
    BACKWARD_KICKS,
    DEFAULT_KICKS,
    FALL_HIP_HEIGHT,
    FALL_TORSO_ANGLE,
    StartupChoice,
    choose_kick,
    fall_reason,
)

__all__ = ["FALL_HIP_HEIGHT", "FALL_TORSO_ANGLE", "PLANTS", "BipedLoop", "BipedParams", "BipedRun", "plot_phases",
           "run_biped", "summarize"]

#: the plants :class:`BipedLoop` drives
PLANTS = ("hybrid", "mujoco")
STARTUPS = ("none", "predict")


@dataclass
class BipedParams:
    """Controller and plant settings (Table II unless stated).

    Attributes:
        horizon: ``T`` [s] (Table II: 1.0). ``0.7`` gives a more robust gait on these plants
            (longer walks without a fall, MuJoCo with a changed torso; figures in
            ``docs/results/biped_*.json``).
        ts: control period = model step [s].
        gamma: ``alpha_d = -gamma J`` [1/s]; R: NVC metric; k: backtracking factor.
        max_backtracks: line-search reductions.
        step_memory: start each line search one step above the last accepted ``beta``
            (:class:`~nvc_pin.control.nvc.NVC` option; ``False`` is Algorithm I).
        plant: ``"hybrid"`` (the hybrid model by ``plant_scheme`` on ``plant_substeps`` substeps)
            or ``"mujoco"`` (:class:`~nvc_pin.sim.plants.mujoco_biped.MujocoBipedPlant`).
        plant_scheme, plant_substeps: the hybrid plant's integrator.
        torso_mass_scale: the plant's torso mass and rotational inertia multiplied (the
            controller's model keeps Table II's robot).
        mujoco_timestep: MuJoCo's step [s]; contact: MuJoCo's feet and ground.
        u_max: motor limit [N m].
        native: the compiled hybrid loops (controller's model and plant) when they build;
            ``False`` is the pure-Python path (same numbers to rounding, slower).
        start_iterations: extra Algorithm I iterations on the plan at the initial state,
            before the first control step (0 = none, the paper's loop).
        startup: ``"none"`` (the paper's loop) or ``"predict"``: the first plan gets the kick
            that :func:`~nvc_pin.systems.biped.startup.choose_kick` predicts to walk (no kick when the
            paper's loop is predicted to walk).
        backward_steps: the touchdown guard (controller's model, hybrid plant and start-up
            predictions) also counts a backward step, the swing foot landing behind the stance
            foot while moving backward (:class:`~nvc_pin.dynamics.hybrid.guard.FootGuard`): a start that
            falls backward can catch itself. Hybrid plant only.
        startup_predict: longest start-up prediction [s]; startup_touchdowns: the steps a
            prediction must make to count as walking; startup_scheme, startup_substeps: how the
            prediction integrates the controller's hybrid model (default RK4 on 2 substeps, as the
            hybrid plant does: the prediction then tells how the plant starts, which the
            controller's Euler step at ``ts`` did not. On the nominal hybrid plant it is an exact
            replay of the plant's first seconds, an idealisation; the stance-rate margin of
            :func:`~nvc_pin.systems.biped.startup.choose_kick` keeps the choice from relying on it).
    """

    horizon: float = 1.0
    ts: float = 0.01
    gamma: float = 0.1
    R: float = 0.1
    k: float = 0.5
    max_backtracks: int = 12
    step_memory: bool = False
    plant: str = "hybrid"
    plant_scheme: str = "rk4"
    plant_substeps: int = 2
    torso_mass_scale: float = 1.0
    mujoco_timestep: float = 0.0005
    contact: FootContact = field(default_factory=FootContact)
    u_max: float = 30.0
    native: bool = True
    start_iterations: int = 0
    startup: str = "none"
    startup_predict: float = 5.0
    startup_touchdowns: int = 4
    startup_scheme: str = "rk4"
    startup_substeps: int = 2
    backward_steps: bool = False

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise InvalidParameter("plant", self.plant, f"one of {', '.join(PLANTS)}")
        if self.startup not in STARTUPS:
            raise InvalidParameter("startup", self.startup, f"one of {', '.join(STARTUPS)}")
        if not (np.isfinite(self.torso_mass_scale) and self.torso_mass_scale > 0):
            raise InvalidParameter("torso_mass_scale", self.torso_mass_scale, "a finite factor > 0")
        if self.backward_steps and self.plant != "hybrid":
            raise InvalidParameter("backward_steps", self.backward_steps, "False on the MuJoCo plant (hybrid only)")

    def record(self) -> dict:
        """JSON-ready copy of the settings."""
        return dataclasses.asdict(self)


@dataclass
class BipedRun:
    """A closed-loop walk.

    Attributes:
        times (K+1,) [s]; states (K+1, 10) ours; controls (K, 2) [N m]; compute_times (K,) [s]
        of the controller (wall); cpu_times (K,) [s] of the controller (this process's CPU);
        plant_times (K,) [s] of the plant step (wall); loop_times (K,) [s] of each whole control
        period (controller + plant + bookkeeping, wall); contact_forces (K, 3) [N] stance force
        at the start of each period; impacts: list of ``(t [s], stance toe x [m] after the
        impact)``; status; wall_time / cpu_time [s]: the whole loop, wall and process CPU;
        plant: :meth:`BipedLoop.plant_record` at the end; startup: the start-up choice's record.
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
    plant: dict = field(default_factory=dict)
    startup: dict | None = None

    @property
    def fell(self) -> bool:
        return self.status.startswith("fell") or self.status.startswith("diverged")

    def paper_states(self) -> np.ndarray:
        """States in the paper's coordinates (K+1, 10)."""
        return biped.to_paper(self.states)


class BipedLoop:
    """Controller + plant + bookkeeping, steppable (the push map restores and replays from a snapshot).

    Attributes:
        robot: the controller's robot (Table II); problem, controller: its NVC.
        plant: the hybrid discretization (RK4) or the MuJoCo plant; both hand back states in the
            controller's labelling (leg 1 = stance leg), list the touchdowns of the last step in
            ``plant.events`` and the stance force in ``plant.contact_force``.
        startup: the :class:`~nvc_pin.systems.biped.startup.StartupChoice` of the first control step
            (``params.startup == "predict"``), else ``None``.
    """

    def __init__(self, params: BipedParams | None = None):
        self.params = p = params or BipedParams()
        self.robot = biped.make_robot(u_max=p.u_max)
        model = biped.make_discretization(self.robot, p.ts, native=p.native, backward=p.backward_steps)
        self.problem = biped.make_problem(self.robot, horizon=p.horizon, dt=p.ts, discretization=model)
        self.controller = self.make_controller()
        self.plant = self._make_plant()
        self.plant.record_contact_force = True
        self._guard = model.system.guard
        self.startup: StartupChoice | None = None
        self.last_cpu = self.last_plant = 0.0

    def make_controller(self) -> NVC:
        """A fresh NVC on the controller's problem with :attr:`params`' settings."""
        p = self.params
        return NVC(self.problem, R=p.R, gamma=p.gamma, k=p.k, max_backtracks=p.max_backtracks,
                   step_memory=p.step_memory)

    def _make_plant(self):
        p = self.params
        scale = {"torso": p.torso_mass_scale} if p.torso_mass_scale != 1.0 else None
        if p.plant == "mujoco":
            from ...sim.plants.mujoco_biped import MujocoBipedPlant

            return MujocoBipedPlant(biped.URDF_PATH, self.robot, p.ts, timestep=p.mujoco_timestep,
                                    contact=p.contact, scale_mass=scale)
        robot = self.robot
        if scale:
            from ...sim.plants.model import scaled_model

            robot = dataclasses.replace(robot, model=scaled_model(robot.model, scale))
        return biped.make_discretization(robot, p.ts, scheme=p.plant_scheme, substeps=p.plant_substeps,
                                         native=p.native, backward=p.backward_steps)

    def plant_record(self) -> dict:
        """What the loop drives: the plant's kind and settings (MuJoCo: its contact record too)."""
        p = self.params
        if p.plant == "mujoco":
            return {**self.plant.describe(), **self.plant.contact_record()}
        return {"plant": "hybrid", "scheme": p.plant_scheme, "substeps": p.plant_substeps,
                "torso_mass_scale": p.torso_mass_scale, "compiled": bool(self.plant.uses_native)}

    def reset(self, x: np.ndarray) -> None:
        """Start a walk at ``x``: a plant with its own state (MuJoCo) is set to it."""
        if hasattr(self.plant, "reset"):
            self.plant.reset(x)

    def snapshot(self, x: np.ndarray) -> dict:
        """What a replay needs: the state and the controller's plan (hybrid plant only)."""
        c = self.controller
        return {"x": x.copy(), "plan": c.plan.copy(), "started": c.started}

    def restore(self, snap: dict) -> np.ndarray:
        c = self.controller
        c.plan = snap["plan"].copy()
        c.started = snap["started"]
        return snap["x"].copy()

    def set_push(self, force_x: float | None, x: np.ndarray | None = None, held: bool = True) -> None:
        """A horizontal force [N] on the torso's mass point (0.5 m above the hip), or ``None``.

        The generalized force is ``J(q)^T F`` with ``J`` the Jacobian of the torso mass point
        ``x_hip + 0.5 sin(q3)``. ``held`` (default): ``J`` at the state ``x`` and the force held
        over the control period, as the motor torques are (the compiled plant step takes it);
        ``held=False``: ``J`` at every evaluation of the dynamics (the Python path).

        Raises:
            InvalidParameter: a push on the MuJoCo plant, or ``held`` without ``x``.
        """
        if self.params.plant != "hybrid":
            raise InvalidParameter("plant", self.params.plant, "'hybrid' for pushes")
        stance = self.plant.system.stance
        if force_x is None:
            stance.tau_ext = stance.tau_hold = None
            return
        F = float(force_x)
        if held:
            if x is None:
                raise InvalidParameter("x", None, "the state at the start of the period (held push)")
            stance.tau_ext, stance.tau_hold = None, torso_push(x[:5], F)
        else:
            stance.tau_hold, stance.tau_ext = None, lambda q: torso_push(q, F)

    @staticmethod
    def fall_reason(x: np.ndarray) -> str | None:
        """:func:`~nvc_pin.systems.biped.startup.fall_reason`."""
        return fall_reason(x)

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

    def choose_startup(self, x: np.ndarray) -> StartupChoice:
        """Kick the first plan as :func:`~nvc_pin.systems.biped.startup.choose_kick` predicts (the robot held at
        ``x``); with :attr:`BipedParams.backward_steps` the backward-step kicks are candidates too."""
        p = self.params
        kicks = DEFAULT_KICKS + BACKWARD_KICKS if p.backward_steps else DEFAULT_KICKS
        choice = choose_kick(self.make_controller, self.robot, x, p.ts, p.u_max, kicks,
                             seconds=p.startup_predict, touchdowns=p.startup_touchdowns, native=p.native,
                             scheme=p.startup_scheme, substeps=p.startup_substeps,
                             backward=p.backward_steps)
        c = self.controller
        c.plan = choice.kick.apply(c.plan, p.ts, p.u_max)
        self.startup = choice
        return choice

    def advance(self, x: np.ndarray, t: float):
        """One control period: ``(x_next, u, compute [s], contact force (3,), impact times [s])``.
        The first period starts with the start-up choice (``params.startup``) and
        :meth:`warm_start` (``params.start_iterations``); their time counts in that period's
        compute time."""
        t0, c0 = time.perf_counter(), time.process_time()
        if not self.controller.started:
            if self.params.startup == "predict":
                self.choose_startup(x)
            if self.params.start_iterations:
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


def torso_push(q: np.ndarray, force_x: float) -> np.ndarray:
    """``J^T F`` (5,) [N, N m] of a horizontal force ``force_x`` [N] on the torso mass point
    ``x = x_hip + 0.5 sin(q3)`` at the configuration ``q``."""
    tau = np.zeros(5)
    tau[0] = force_x
    tau[4] = 0.5 * np.cos(q[4]) * force_x
    return tau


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
        x0: initial state (ours); default :func:`nvc_pin.systems.biped.model.standing_state`.
        progress: print a progress line every 10 s of simulated time.
        out_prefix: if given, write ``<prefix>.json`` (summary) and ``<prefix>_phase.png``.
        stop_on_fall: stop at the first fall.

    Returns:
        ``(run, summary)``; see :func:`summarize` for the summary's keys.
    """
    loop = BipedLoop(params)
    p = loop.params
    x = biped.standing_state() if x0 is None else np.asarray(x0, float).copy()
    loop.reset(x)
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
        plant=loop.plant_record(),
        startup=loop.startup.record() if loop.startup is not None else None,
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
        "params": p.record(),
        "plant": run.plant,
        "startup": run.startup,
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
    from ...viz.plots import plot_phase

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
