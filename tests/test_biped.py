"""The three-link biped: model data, coordinates, Table II problem, a short closed loop."""

import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.backends import native
from nvc_pin.control import NVCSettings
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, run_biped
from nvc_pin.systems.biped import model as biped
from tests.conftest import require_native, spy_discretizations

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the closed loop with and without the compiled hybrid loops at Table II's T = 1.0 s: the
#: controller's Jacobians differ in rounding, so the walks agree to these [rad, m, N m]
#: (measured over 0.3 s: 2.5e-10 and 4.3e-8; at T = 0.7 s: 9e-12 and 8e-10)
CLOSED_LOOP_STATE_TOL = 5e-10
CLOSED_LOOP_CONTROL_TOL = 1e-7


@pytest.fixture(scope="module")
def robot():
    return biped.make_robot()


def test_model_masses_and_inertias(robot):
    model = robot.model
    data = model.createData()
    assert model.nq == model.nv == 5
    assert sum(i.mass for i in model.inertias) == pytest.approx(35.0)
    by_name = {model.names[i]: model.inertias[i] for i in range(1, model.njoints)}
    assert by_name["hip_z"].mass == pytest.approx(15.0)
    for leg in ("leg1", "leg2"):
        assert by_name[leg].mass == pytest.approx(5.0)
        assert np.allclose(by_name[leg].lever, [0, 0, -0.5])
        assert by_name[leg].inertia[1, 1] == pytest.approx(1.25)
    assert by_name["torso"].mass == pytest.approx(10.0)
    assert np.allclose(by_name["torso"].lever, [0, 0, 0.5])
    assert by_name["torso"].inertia[1, 1] == pytest.approx(2.5)
    # standing: COM straight above the toes at (15*1 + 2*5*0.5 + 10*1.5) / 35 = 1 m
    pin.centerOfMass(model, data, biped.standing_state()[:5])
    assert np.allclose(data.com[0], [0, 0, (15 * 1.0 + 2 * 5 * 0.5 + 10 * 1.5) / 35.0])


def test_actuation_is_two_torso_leg_motors(robot):
    B = robot.actuation
    assert B.shape == (5, 2)
    assert np.array_equal(B[:, 0], [0, 0, 1, 0, -1]) and np.array_equal(B[:, 1], [0, 0, 0, 1, -1])
    assert np.array_equal(robot.u_max, [30, 30]) and np.array_equal(robot.u_min, [-30, -30])
    # internal torques: no net generalized force on the hip translation
    assert np.allclose(B[:2], 0)


def test_paper_coordinates_round_trip_and_signs(robot):
    rng = np.random.default_rng(0)
    xp = rng.normal(size=10)
    assert np.allclose(biped.to_paper(biped.from_paper(xp)), xp)
    x = biped.from_paper(biped.TABLE_II["x_d"])
    # place the hip so that the stance toe is on the ground
    x[1] = np.cos(x[2])
    stance, swing = biped.feet(robot, x)
    assert stance[0] < x[0] < swing[0]  # stance foot behind, swing foot ahead of the hip
    assert stance[2] == pytest.approx(0.0, abs=1e-12) and swing[2] == pytest.approx(0.0, abs=1e-12)
    assert swing[0] - stance[0] == pytest.approx(2 * np.sin(np.pi / 8))
    assert x[4] > 0  # torso leaning forward (+x)


def test_table_ii_problem(robot):
    prob = biped.make_problem(robot)
    assert prob.N == 100 and prob.dt == 0.01
    w = np.diag(prob.cost_model.Q)
    assert np.allclose(np.abs(biped.to_paper(w)), biped.TABLE_II["Q"])  # weights carry no sign
    assert np.allclose(biped.to_paper(prob.cost_model.x_goal), biped.TABLE_II["x_d"])


def test_standing_state(robot):
    x = biped.standing_state()
    stance, swing = biped.feet(robot, x)
    assert np.allclose(stance, 0) and np.allclose(swing, 0)
    assert x[1] == 1.0 and not np.any(x[5:])


def test_short_closed_loop_starts_a_gait():
    _, s = run_biped(2.5, progress=False)
    assert not s["fell"]
    assert s["steps"] >= 1  # the first touchdown comes within ~2 s from rest
    assert s["distance"] > 0.2
    assert s["contact"]["fraction_normal_negative"] == 0.0
    json.dumps(s)


def test_compiled_closed_loop_equals_the_python_path(monkeypatch):
    """The closed loop (controller's model and plant) with the compiled hybrid loops and with
    the pure-Python path: the same walk to rounding, and both timings are recorded. With the
    paper's one iteration per control step over 0.3 s; with the default three over 0.1 s, since
    each iteration's accept / reject decision amplifies the paths' last-digit differences (with
    three iterations, measured: 2e-14 after 10 steps, 1e-7 after 15, 1e-2 after 30)."""
    require_native("hybrid_sweeps")
    made = spy_discretizations(monkeypatch)
    fast, sf = run_biped(0.3, params=BipedParams(backend="compiled", nvc=NVCSettings.biped(iterations=1)), progress=False)
    assert [d.uses_native for d in made] == [True, True]  # the model and the plant ran compiled
    slow, ss = run_biped(0.3, params=BipedParams(backend="python", nvc=NVCSettings.biped(iterations=1)), progress=False)
    assert [d.uses_native for d in made[2:]] == [False, False]
    assert np.abs(fast.states - slow.states).max() <= CLOSED_LOOP_STATE_TOL
    assert np.abs(fast.controls - slow.controls).max() <= CLOSED_LOOP_CONTROL_TOL
    fast3, _ = run_biped(0.1, params=BipedParams(backend="compiled"), progress=False)
    slow3, _ = run_biped(0.1, params=BipedParams(backend="python"), progress=False)
    assert fast3.controls.shape[0] == 10
    assert np.abs(fast3.states - slow3.states).max() <= CLOSED_LOOP_STATE_TOL
    assert np.abs(fast3.controls - slow3.controls).max() <= CLOSED_LOOP_CONTROL_TOL
    for s in (sf, ss):
        assert s["loop_ms_per_step"]["median"] >= s["compute_ms_per_step"]["median"]
        assert s["plant_ms_per_step"]["median"] > 0
        assert s["realtime_factor_cpu_with_plant"] > 0
    assert (sf["params"]["backend"], ss["params"]["backend"]) == ("compiled", "python")


def test_warm_start_lowers_the_cost_of_the_first_plan():
    loop = BipedLoop(BipedParams())
    x = biped.standing_state()
    J0 = loop.problem.cost(x, loop.controller.plan)
    n = loop.warm_start(x, 3)
    assert 1 <= n <= 3
    assert loop.problem.cost(x, loop.controller.plan) < J0
    assert not loop.controller._started  # the first control step still starts from this plan unshifted
    _, s = run_biped(0.05, params=BipedParams(start_iterations=2), progress=False)
    assert s["params"]["start_iterations"] == 2 and not s["fell"]


def test_torso_kick_is_applied():
    _, s = run_biped(0.3, torso_kick=-0.15, every=0.1, progress=False)
    assert s["kicks"] == 2


def test_fall_criterion():
    loop = BipedLoop(BipedParams())
    x = biped.standing_state()
    assert loop.fall_reason(x) is None
    y = x.copy()
    y[1] = 0.69
    assert "hip height" in loop.fall_reason(y)
    y = x.copy()
    y[4] = np.deg2rad(61)
    assert "theta_t" in loop.fall_reason(y)


def test_demo_runs_headless(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    out = subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "demos", "biped_walk.py"),
            "--duration",
            "0.3",
            "--quiet",
            "--out",
            str(tmp_path / "walk"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert s["duration"] == pytest.approx(0.3)
    assert os.path.isfile(tmp_path / "walk.json") and os.path.isfile(tmp_path / "walk_phase.png")


def test_cli_run_biped_reports_the_whole_loop_realtime_factors(tmp_path, monkeypatch):
    """``nvc-pin run biped`` asks for the compiled loops and runs them whenever they load."""
    from nvc_pin.cli.main import main

    made = spy_discretizations(monkeypatch)
    out = tmp_path / "walk.json"
    assert main(["run", "biped", "--duration", "0.05", "--quiet", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    compiled = native.load("hybrid_sweeps") is not None
    assert not s["fell"] and s["params"]["backend"] == "auto"
    assert [d.uses_native for d in made] == [compiled, compiled]  # the controller's model and the plant
    assert s["realtime_factor_with_plant"] > 0 and s["realtime_factor_cpu_with_plant"] > 0
    assert s["loop_ms_per_step"]["median"] >= s["plant_ms_per_step"]["median"] > 0
