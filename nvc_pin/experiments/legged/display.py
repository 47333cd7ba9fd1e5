"""What a legged recording draws besides the robot: contact forces as arrows at the feet, foot
targets as spheres (:func:`legged_markers`)."""

from __future__ import annotations

import numpy as np

from ...systems.legged.run import LeggedRun
from ...viz.markers import ArrowMarker, Markers, PointMarker

#: colours of the four feet (FL, FR, HL, HR)
FOOT_COLORS = ((0.85, 0.2, 0.2), (0.2, 0.45, 0.9), (0.95, 0.6, 0.1), (0.3, 0.7, 0.3))


def legged_markers(run: LeggedRun, weight: float) -> Markers:
    """Markers on the run's time grid (K+1 samples): per foot, its contact force (an arrow whose
    length is 0.3 m per weight ``weight`` [N]) and its target (a small sphere)."""
    K = len(run.t)
    points, arrows = [], []
    scale = 0.3 / weight
    for i in range(run.feet.shape[1]):
        forces = np.vstack([run.forces[:, i], run.forces[-1:, i]])[:K]
        targets = np.vstack([run.targets[:, i], run.targets[-1:, i]])[:K]
        color = FOOT_COLORS[i % len(FOOT_COLORS)]
        arrows.append(ArrowMarker(f"force{i}", run.feet[:, i], np.nan_to_num(forces), scale=scale, color=color,
                                  radius=0.004))
        points.append(PointMarker(f"target{i}", np.nan_to_num(targets), color=color, radius=0.012))
    return Markers(points=points, arrows=arrows)


def plot_legged(run: LeggedRun, legged, path: str) -> None:
    """A PNG of the run: base height and forward speed, the feet's normal forces, the update time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    t = run.t
    ax[0].plot(t, run.X[:, 2], label="base height")
    ax[0].axhline(legged.x_stand[2], ls=":", c="k", label="standing")
    ax[0].set_ylabel("m")
    ax[0].legend(loc="best")
    vx = np.gradient(run.X[:, 0], t) if len(t) > 1 else np.zeros_like(t)
    ax[1].plot(t, vx)
    ax[1].set_ylabel("forward speed [m/s]")
    for i, c in enumerate(FOOT_COLORS[: run.forces.shape[1]]):
        ax[2].plot(t[1:], run.forces[:, i, 2], color=c, lw=0.8, label=legged.feet[i])
    ax[2].set_ylabel("normal force [N]")
    ax[2].legend(loc="best", ncol=4, fontsize="small")
    ax[3].plot(t[:-1], 1e3 * run.compute)
    ax[3].set_ylabel("update [ms]")
    ax[3].set_xlabel("t [s]")
    for p in run.pushes:
        for a in ax:
            a.axvspan(p.time, p.time + p.duration, color="0.85")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
