"""Run and phase figures are written and carry content."""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pytest

from nvc_pin.exceptions import VisualizationError
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.viz.plots import plot_phase, plot_run, state_coordinates

Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def run():
    robot = Robot.from_urdf(project_urdf("cartpole"), actuated_joints=["slider"])
    k, dt = 100, 0.02
    t = np.arange(k + 1) * dt
    th = np.pi + 4.0 * t  # more than a turn: must be unwrapped
    states = np.c_[np.sin(t), np.cos(th), np.sin(th), np.cos(t), np.full_like(t, 4.0)]
    return SimpleNamespace(times=t, states=states, controls=np.clip(30 * np.sin(5 * t[:-1]), -20, 20)[:, None],
                           costs=np.exp(-t[:-1]) + 0.01, compute_times=np.full(k, 0.005), robot=robot,
                           events=[(1.0, "kick")])


def _nontrivial(path: str) -> None:
    assert os.path.getsize(path) > 10_000
    img = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert img.shape[0] > 300 and img.shape[1] > 300
    assert img.std() > 10.0


def test_plot_run_writes_a_figure(run, tmp_path):
    path = plot_run(run, tmp_path / "figs" / "run.png")
    assert path.endswith("run.png")
    _nontrivial(path)


def test_plot_run_checks_labels(run, tmp_path):
    with pytest.raises(VisualizationError, match="state_labels"):
        plot_run(run, tmp_path / "run.png", state_labels=["x"])


def test_state_coordinates_unwrap_continuous_joints(run):
    pos, vel = state_coordinates(run.robot.model, run.states)
    np.testing.assert_allclose(np.diff(pos[:, 1]), 4.0 * 0.02, atol=1e-9)
    np.testing.assert_allclose(vel[:, 1], 4.0)


def test_plot_phase_writes_a_figure(tmp_path):
    t = np.linspace(0, 5, 300)
    ang = np.c_[np.sin(t), 0.5 * np.cos(2 * t)]
    path = plot_phase(t, ang, np.gradient(ang, t, axis=0), ["stance", "swing"], tmp_path / "phase.png")
    _nontrivial(path)
    with pytest.raises(VisualizationError):
        plot_phase(t, ang, ang[:, :1], ["a", "b"], tmp_path / "bad.png")
