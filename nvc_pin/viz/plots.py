"""Figures of closed-loop runs, reusable by experiment scripts.

Figures are plain ``matplotlib.figure.Figure`` objects rendered by Agg on save: no pyplot
state and no global backend switch, so this works headless and inside notebooks alike.

:func:`plot_run` takes any object with ``times`` (K+1,) [s], ``states`` (K+1, nq+nv),
``controls`` (K, nu), ``costs`` (K,), ``compute_times`` (K,) [s] and ``robot``, and
optionally ``events`` (list of ``(time, label)``). The ``axes_*`` helpers draw one panel
each into a given matplotlib ``Axes``, for figures composed elsewhere.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..exceptions import VisualizationError


def tangent_labels(model: pin.Model) -> list[str]:
    """One label per velocity coordinate: the joint name, indexed if it has several."""
    labels: list[str] = []
    for j, name in zip(list(model.joints)[1:], list(model.names)[1:]):
        labels += [name] if j.nv == 1 else [f"{name}[{k}]" for k in range(j.nv)]
    return labels


def state_coordinates(model: pin.Model, states: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Positions in tangent coordinates and velocities of a state trajectory.

    A position is ``pin.difference(model, q_neutral, q)`` (an angle [rad] for a continuous
    joint, an offset [m] for a prismatic one), unwrapped in time so a full turn does not
    jump by 2 pi.

    Returns:
        ``(positions, velocities)``, each ``(T, nv)``.
    """
    x = np.asarray(states, dtype=float)
    if x.ndim != 2 or x.shape[1] != model.nq + model.nv:
        raise VisualizationError(f"states has shape {x.shape}; expected (T, {model.nq + model.nv})")
    q0 = pin.neutral(model)
    pos = np.array([pin.difference(model, q0, q) for q in x[:, : model.nq]])
    return np.unwrap(pos, axis=0), x[:, model.nq :]


def _events(ax: Axes, events: Sequence[tuple[float, str]] | None, label: bool = False) -> None:
    for t, name in events or []:
        ax.axvline(t, color="0.6", lw=0.6, ls=":")
        if label:
            ax.annotate(str(name), (t, 1.0), xycoords=("data", "axes fraction"), fontsize=6, rotation=90,
                        va="top", ha="right", color="0.4")


def axes_series(ax: Axes, times: np.ndarray, values: np.ndarray, labels: Sequence[str], ylabel: str,
                steps: bool = False) -> None:
    """Plot the columns of ``values`` against ``times`` (``steps``: zero-order hold)."""
    for i in range(values.shape[1]):
        lab = labels[i] if i < len(labels) else f"[{i}]"
        if steps:
            ax.step(times, values[:, i], where="post", label=lab, lw=1.2)
        else:
            ax.plot(times, values[:, i], label=lab, lw=1.2)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if values.shape[1] <= 8:
        ax.legend(loc="upper right", fontsize=7, ncol=min(values.shape[1], 4))


def axes_controls(ax: Axes, times: np.ndarray, controls: np.ndarray, labels: Sequence[str],
                  u_min: npt.ArrayLike | None = None, u_max: npt.ArrayLike | None = None) -> None:
    """Controls held over each step (``times`` has one more entry than ``controls``), with limits."""
    u = np.vstack([controls, controls[-1:]])  # repeat the last value so the final step is drawn
    axes_series(ax, times[: len(u)], u, labels, "control u", steps=True)
    colors = [line.get_color() for line in ax.get_lines()]
    for bound in (u_min, u_max):
        if bound is None:
            continue
        for i, b in enumerate(np.broadcast_to(np.asarray(bound, float), (u.shape[1],))):
            if np.isfinite(b):
                ax.axhline(b, color=colors[i % len(colors)], ls="--", lw=0.8, alpha=0.7)


def axes_cost(ax: Axes, times: np.ndarray, costs: np.ndarray) -> None:
    """Plan cost J at each control step (log scale when positive)."""
    ax.plot(times[: len(costs)], costs, color="k", lw=1.2)
    if np.all(costs[np.isfinite(costs)] > 0) and np.any(np.isfinite(costs)):
        ax.set_yscale("log")
    ax.set_ylabel("cost J")
    ax.grid(True, alpha=0.3, which="both")


def axes_compute_time(ax: Axes, times: np.ndarray, compute_times: np.ndarray, period: float | None) -> None:
    """Compute time per control step [ms], with the real-time limit (the control period)."""
    ms = 1e3 * np.asarray(compute_times, float)
    ax.plot(times[: len(ms)], ms, color="tab:purple", lw=0.8, label="compute time")
    if period is not None and period > 0:
        ax.axhline(1e3 * period, color="tab:red", ls="--", lw=1.0, label=f"real time ({1e3 * period:.3g} ms)")
        late = np.count_nonzero(ms > 1e3 * period)
        ax.set_title(f"{late} of {len(ms)} steps over real time; median {np.median(ms):.3g} ms", fontsize=8)
    ax.set_ylabel("compute [ms]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)


def plot_run(result: object, path: str | os.PathLike, state_labels: Sequence[str] | None = None,
             title: str | None = None, control_period: float | None = None, dpi: int = 120) -> str:
    """Five stacked panels of a closed-loop run: positions, velocities, controls, cost, compute time.

    Args:
        result: duck-typed run result (see the module docstring).
        path: output image file (``.png``, ``.pdf``, ...; folders are created).
        state_labels: ``2 nv`` labels (positions then velocities); default from joint names.
        title: figure title, default the robot's name.
        control_period: real-time limit [s]; default the median step of ``times``.
        dpi: resolution of raster output.

    Returns:
        The path written, as a string.
    """
    robot = result.robot
    model = robot.model
    times = np.asarray(result.times, float)
    controls = np.atleast_2d(np.asarray(result.controls, float).reshape(len(result.controls), -1))
    pos, vel = state_coordinates(model, result.states)
    if len(times) != len(pos) or len(controls) not in (len(times) - 1, len(times)):
        raise VisualizationError(
            f"times {times.shape}, states {np.shape(result.states)} and controls {controls.shape} do not match; "
            "expected (K+1,), (K+1, nq+nv) and (K, nu)"
        )
    nv = model.nv
    labels = list(state_labels) if state_labels is not None else []
    if labels and len(labels) != 2 * nv:
        raise VisualizationError(f"state_labels has {len(labels)} entries; expected 2 nv = {2 * nv}")
    names = tangent_labels(model)
    pos_labels = labels[:nv] or names
    vel_labels = labels[nv:] or [f"d{n}/dt" for n in names]
    period = control_period if control_period is not None else (float(np.median(np.diff(times))) if len(times) > 1 else None)
    events = getattr(result, "events", None)

    fig = Figure(figsize=(8, 11))
    axes = fig.subplots(5, 1, sharex=True)
    axes_series(axes[0], times, pos, pos_labels, "position [m, rad]")
    axes_series(axes[1], times, vel, vel_labels, "velocity [m/s, rad/s]")
    axes_controls(axes[2], times, controls, getattr(robot, "input_names", ()),
                  getattr(robot, "u_min", None), getattr(robot, "u_max", None))
    axes_cost(axes[3], times, np.asarray(result.costs, float))
    axes_compute_time(axes[4], times, np.asarray(result.compute_times, float), period)
    for i, ax in enumerate(axes):
        _events(ax, events, label=i == 0)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title if title is not None else str(getattr(robot, "name", "run")))
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_phase(times: npt.ArrayLike, angles: npt.ArrayLike, rates: npt.ArrayLike, labels: Sequence[str],
               path: str | os.PathLike, title: str | None = None, dpi: int = 120) -> str:
    """Phase portraits (angle vs rate), one panel per coordinate, coloured by time.

    Args:
        times: ``(T,)`` [s].
        angles: ``(T, m)`` [rad] (or any position unit).
        rates: ``(T, m)`` [rad/s].
        labels: ``m`` names, e.g. ``["stance leg", "swing leg", "torso"]``.
        path: output image file.
        title: figure title.
        dpi: resolution of raster output.

    Returns:
        The path written, as a string.
    """
    t = np.asarray(times, float).ravel()
    a = np.asarray(angles, float).reshape(len(t), -1)
    r = np.asarray(rates, float).reshape(len(t), -1)
    if a.shape != r.shape or len(labels) != a.shape[1]:
        raise VisualizationError(
            f"angles {a.shape}, rates {r.shape} and {len(labels)} labels do not match; expected (T, m), (T, m), m"
        )
    m = a.shape[1]
    fig = Figure(figsize=(4 * m + 1, 3.8), layout="constrained")
    axes = fig.subplots(1, m, squeeze=False)
    for i, ax in enumerate(axes[0]):
        sc = ax.scatter(a[:, i], r[:, i], c=t, s=2, cmap="viridis")
        ax.plot(a[:, i], r[:, i], color="0.7", lw=0.4, zorder=0)
        ax.plot(a[0, i], r[0, i], "go", ms=6, label="start")
        ax.plot(a[-1, i], r[-1, i], "rs", ms=6, label="end")
        ax.set_xlabel(f"{labels[i]} [rad]")
        ax.set_ylabel(f"{labels[i]} rate [rad/s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.colorbar(sc, ax=axes[0].tolist(), label="time [s]")
    if title:
        fig.suptitle(title)
    return _save(fig, path, dpi)


def _save(fig: Figure, path: str | os.PathLike, dpi: int) -> str:
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
