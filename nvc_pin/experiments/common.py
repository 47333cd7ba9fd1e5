"""Cart-pole trials shared by the experiments: a controller by name on Table II, one closed-loop run.

Every run drives the plant of a :class:`~nvc_pin.sim.plants.PlantSpec` (default RK4 with 5 substeps
per period: not the controller's own model), built inside the trial so that the spec, not the
plant, travels to the parallel workers.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..sim.plants import PlantSpec
from ..systems.cartpole import (
    CartPoleParams,
    cartpole_controller,
    cartpole_problem,
    cartpole_robot,
    initial_state,
    inversion_outcome,
    paper_state,
)


def run_cartpole(name: str, theta0: float, duration: float, p: CartPoleParams | None = None, Q_paper=None,
                 keep_trajectory: bool = False, progress: bool = False, overrides: dict | None = None,
                 plant: PlantSpec | None = None) -> dict:
    """One closed-loop inversion; a JSON-ready dict (trajectories only with ``keep_trajectory``).

    Args:
        name: the controller (:func:`~nvc_pin.control.registry.make_controller`).
        theta0: initial angle [rad]; duration: simulated time [s].
        p: the cart-pole and controller settings (default :class:`CartPoleParams`).
        Q_paper: weights on ``(x_c, xdot_c, theta, thetadot)`` in place of ``p.Q_paper``.
        keep_trajectory: add ``times``, ``theta``, ``x_c``, ``u`` and ``cost``.
        progress: show a progress bar.
        overrides: arguments of the controller's constructor (e.g. ``{"gamma": 1.0}``).
        plant: the plant, noise and delay (default ``PlantSpec()``: RK4, 5 substeps).
    """
    from ..sim.closed_loop import simulate

    p = p or CartPoleParams()
    spec = plant or PlantSpec()
    ctl = cartpole_controller(name, p, Q_paper=Q_paper, **(overrides or {}))
    robot = ctl.problem.robot
    x0 = initial_state(robot, theta0)
    res = simulate(ctl, x0, duration, plant=spec.build(robot, ctl.dt), progress=progress, **spec.sim_options())
    out = inversion_outcome(res)
    P = paper_state(res.states)
    ms = res.compute_ms()
    out.update(
        controller=name, theta0=float(theta0), duration=float(duration), status=res.status_text,
        final_cost=float(res.costs[-1]) if res.costs.size else float("nan"),
        final_state_paper=P[-1].tolist(), compute_ms_median=ms["median"], compute_ms_p90=ms["p90"],
        max_abs_u=float(np.abs(res.controls).max()) if res.controls.size else 0.0,
    )
    if keep_trajectory:
        out["times"] = res.times.tolist()
        out["theta"] = np.unwrap(P[:, 2]).tolist()
        out["x_c"] = P[:, 0].tolist()
        out["u"] = res.controls[:, 0].tolist()
        out["cost"] = res.costs.tolist()
    return out


def plant_record(spec: PlantSpec | None, p: CartPoleParams) -> dict:
    """The JSON record of the plant the trials of ``spec`` run on (:meth:`PlantSpec.record`).

    Building it in the calling process also checks the spec (link and joint names, factors,
    sigmas) before any worker starts.
    """
    spec = spec or PlantSpec()
    robot = cartpole_robot(p.u_max)
    discretization = cartpole_problem(p, robot).discretization if spec.kind == "model" else None
    return spec.record(robot, p.ts, discretization)


def code_version() -> str:
    """``git describe --always --dirty`` of the source tree (:func:`nvc_pin.experiments.provenance.code_version`):
    results depend on the controller code, so every JSON records it."""
    from .provenance import code_version as describe

    return describe()


def write_json(path: str | None, data: dict) -> None:
    """Write ``data`` with its ``code_version`` and its provenance (command, date, machine:
    :func:`nvc_pin.experiments.provenance.stamp`), folders created."""
    if not path:
        return
    from .provenance import stamp

    data.setdefault("code_version", code_version())
    stamp(data)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, default=float)


def new_figure(rows: int, cols: int = 1, size=(8.0, 6.0)):
    """A headless matplotlib figure and its axes grid."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, constrained_layout=True)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def save_figure(fig, path: str | None, dpi: int = 110) -> None:
    """Save a PNG (folders created)."""
    if not path:
        return
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=dpi)
