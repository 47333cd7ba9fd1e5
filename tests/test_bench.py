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
    text = bench.format_scaling(res)
    assert "ur5" in text and "linear fit" in text


def test_crocoddyl_python_must_be_an_interpreter(tmp_path):
    with pytest.raises(InvalidParameter, match="crocoddyl-python"):
        bench.crocoddyl_python(str(tmp_path / "missing"))
