"""The benchmark helpers behind ``nvc-pin bench`` measure what they say (no timing asserted)."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin import bench
from nvc_pin.exceptions import InvalidParameter, SolverError


def test_nvc_iteration_refuses_to_time_a_failing_update():
    """talos_arm's zero-torque rollout diverges at dt = 10 ms: timing it would time nothing."""
    robot = bench._scaling_robot("talos_arm")
    with pytest.raises(SolverError, match="talos_arm"):
        bench.nvc_iteration_ms(robot, 200, 0.01, 1)
    t, floor = bench.nvc_iteration_ms(robot, 50, bench.MODEL_DT, 1)
    assert t > 0 and floor > 0


def test_scaling_table_has_every_row():
    res = bench.bench_scaling(repeats=1, horizons=(20, 40), robots=("cartpole", "ur5"), python_path=False)
    assert [r["N"] for r in res["by_horizon"]] == [20, 40]
    assert [r["robot"] for r in res["by_model"]] == ["cartpole", "ur5"]
    assert all(np.isfinite(r["ratio"]) and r["ratio"] > 0 for r in res["by_model"])
    for r in res["by_horizon"] + res["by_model"]:
        assert r["ilqr_error"] is None
        assert np.isfinite(r["ilqr_ms"]) and r["ilqr_ms"] > 0 and r["ilqr_forward_per_it"] >= 1
        assert r["nvc_ilqr_ratio"] == pytest.approx(r["nvc_ms"] / r["ilqr_ms"], rel=1e-12)
    text = bench.format_scaling(res)
    assert "ur5" in text and "linear fit" in text and "iLQR [ms]" in text and "NVC/iLQR" in text


def test_ilqr_iteration_times_the_shared_problem():
    """Both controllers time one problem; iLQR's update is reset, so every call runs ITERATIONS."""
    robot = bench._scaling_robot("cartpole")
    setup = bench.scaling_problem(robot, 30, bench.MODEL_DT)
    t, fwd = bench.ilqr_iteration_ms(robot, 30, bench.MODEL_DT, 3, setup=setup)
    assert np.isfinite(t) and t > 0 and fwd >= 1
    t_nvc, _ = bench.nvc_iteration_ms(robot, 30, bench.MODEL_DT, 1, setup=setup)
    assert np.isfinite(t_nvc) and t_nvc > 0


def test_a_refused_ilqr_row_is_shown_not_raised(monkeypatch):
    """A failing iLQR update leaves its reason in the row and the table, the bench goes on."""

    def refuse(robot, N, dt, setup):
        raise SolverError(f"the timed iLQR update on {robot.name!r} did not run 5 accepted iterations")

    monkeypatch.setattr(bench, "ilqr_update", refuse)
    res = bench.bench_scaling(repeats=1, horizons=(20, 40), robots=("cartpole",), python_path=False)
    row = res["by_model"][0]
    assert row["ilqr_ms"] is None and row["nvc_ilqr_ratio"] is None and "accepted iterations" in row["ilqr_error"]
    text = bench.format_scaling(res)
    assert "failed" in text and "iLQR failed on cartpole" in text


def test_ilqr_iteration_refuses_to_time_a_failing_update():
    """talos_arm's zero-torque rollout diverges at dt = 10 ms: iLQR has nothing to improve."""
    robot = bench._scaling_robot("talos_arm")
    with pytest.raises(SolverError, match="talos_arm"):
        bench.ilqr_iteration_ms(robot, 200, 0.01, 1)


def test_crocoddyl_python_must_be_an_interpreter(tmp_path):
    with pytest.raises(InvalidParameter, match="crocoddyl-python"):
        bench.crocoddyl_python(str(tmp_path / "missing"))


def test_alternating_medians_call_each_function_in_turn():
    calls = []
    meds = bench.alternating_medians_ms([lambda: calls.append("a"), lambda: calls.append("b")], 3)
    assert calls == ["a", "b"] * 3 and len(meds) == 2 and all(m >= 0 for m in meds)
