"""The command line: each documented command runs, writes what it says, and reports user
errors in one line with exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from nvc_pin.backends import native
from nvc_pin.cli.main import main
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.systems.cartpole import CartPoleParams


def test_run_cartpole_json_summary(tmp_path):
    out = tmp_path / "cp.json"
    # the inversion within 5 s is asserted on the controller's own model
    rc = main(["run", "cartpole", "--duration", "5", "--plant", "model", "--json", str(out), "--quiet"])
    s = json.loads(out.read_text())
    assert rc == 0 and s["success"] is True
    for key in ("success", "converged_at", "final_state", "max_abs_u", "compute_ms_per_step", "realtime_factor"):
        assert key in s
    assert set(s["compute_ms_per_step"]) == {"median", "p90", "max"}
    assert 0 < s["converged_at"] < 5 and max(s["max_abs_u"]) <= 20.0


def test_run_cartpole_plot_and_html(tmp_path):
    plot, html = tmp_path / "run.png", tmp_path / "run.html"
    rc = main(["run", "cartpole", "--duration", "1", "--plot", str(plot), "--html", str(html), "--quiet"])
    assert rc == 1  # not inverted within 1 s: the exit status says so
    assert plot.stat().st_size > 10_000
    text = html.read_text()
    assert "<html" in text.lower() and "animation" in text.lower()


@pytest.mark.parametrize(
    "argv",
    [
        ["urdf", "double_pendulum", "--start-q", "3.14159,0", "--goal-q", "3.64159,-0.5"],
        ["urdf", "ur5", "--goal-q", "0.5,-1.0,1.0,0,0.5,0"],
    ],
)
def test_urdf_command_reaches_the_goal_and_records_it(tmp_path, argv):
    out, html = tmp_path / "u.json", tmp_path / "u.html"
    rc = main(argv + ["--json", str(out), "--html", str(html), "--quiet"])
    s = json.loads(out.read_text())
    assert rc == 0 and s["reached"], s["final_position_error"]
    assert s["final_position_error"] < 0.02 and s["final_velocity"] < 0.1 and 0 < s["time_to_goal"] < 6
    assert s["max_limit_violation"] == 0.0 and s["plant"]["kind"] == "rk4"
    assert s["settings"]["dt"] * s["control_steps"] == pytest.approx(6.0)
    assert html.stat().st_size > 100_000


def test_run_biped_short(tmp_path):
    out = tmp_path / "b.json"
    main(["run", "biped", "--duration", "2.5", "--json", str(out), "--quiet"])
    s = json.loads(out.read_text())
    for key in ("fell", "steps", "distance", "mean_speed", "compute_ms_per_step", "realtime_factor"):
        assert key in s
    assert s["fell"] is False and s["steps"] >= 1 and s["distance"] > 0


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["urdf", "no_such_robot"], "unknown robot"),
        (["urdf", "ur5", "--actuated", "elbow"], "valid joints"),
        (["urdf", "ur5", "--goal-q", "1,2"], "--goal-q"),
        (["urdf", "/nonexistent/robot.urdf"], "unknown robot"),
        (["bench", "cartpole", "--rounds", "0"], "--rounds"),
        (["bench", "cartpole", "--crocoddyl-python", "/nonexistent/python"], "crocoddyl-python"),
        (["bench", "cartpole", "--controllers", "nvc,foo"], "controllers"),
        (["bench", "cartpole", "--duration", "-1"], "duration"),
    ],
)
def test_user_errors_are_one_line(argv, fragment):
    proc = subprocess.run([sys.executable, "-m", "nvc_pin.cli.main", *argv, "--quiet"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert fragment in lines[0]


def test_bench_cartpole_writes_its_table(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "cartpole", "--duration", "0.1", "--rounds", "1", "--no-crocoddyl", "--json", str(out),
                 "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "NVC" in text and "iLQR" in text and "floor" in text
    res = json.loads(out.read_text())
    assert set(res["controllers"]) == {"nvc", "nvc-paper", "ilqr", "nvc@pinocchio", "ilqr@pinocchio"}
    assert res["plant"]["scheme"] == "rk4" and res["plant"]["substeps"] == 5  # not the controllers' model
    for row in res["controllers"].values():
        assert row["median_ms"] > 0 and len(row["round_medians_ms"]) == 1
    gen = {n: row["generated_step"] for n, row in res["controllers"].items()}
    assert not gen["nvc@pinocchio"] and not gen["ilqr@pinocchio"]  # "@pinocchio": Pinocchio's algorithms
    if native.load() is not None:
        assert gen["nvc"] and gen["ilqr"] and gen["nvc-paper"]
        assert "on the generated step" in text
    assert res["ratios"]["ilqr/nvc"] > 0 and res["ratios"]["ilqr@pinocchio/nvc@pinocchio"] > 0
    assert res["floor_python_ms"] > 0


def test_bench_cartpole_rejects_an_unknown_backend(capsys):
    assert main(["bench", "cartpole", "--controllers", "nvc@cuda", "--no-crocoddyl", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "nvc@cuda" in err and "nvc@pinocchio" in err


def test_run_cartpole_on_pinocchio_or_the_generated_step(tmp_path, capsys):
    runs = {}
    for flag in ([], ["--no-generated"]):
        out = tmp_path / f"run{len(flag)}.json"
        main(["run", "cartpole", "--duration", "0.05", "--quiet", "--json", str(out), *flag])
        runs[bool(flag)] = json.loads(out.read_text())
    assert runs[True]["generated_step"] is False and runs[True]["params"]["generated"] is False
    assert runs[False]["generated_step"] is (native.load() is not None)


# ------------------------------------------------------------------ the plant options
def _run_json(tmp_path, *argv) -> dict:
    out = tmp_path / "run.json"
    assert main(["run", "cartpole", "--duration", "0.2", "--quiet", "--json", str(out), *argv]) in (0, 1)
    return json.loads(out.read_text())


def test_run_cartpole_records_a_mujoco_plant_with_noise_and_delay(tmp_path):
    pytest.importorskip("mujoco")
    s = _run_json(tmp_path, "--plant", "mujoco", "--plant-mass-scale", "pole=1.2", "--plant-damping", "hinge=0.01",
                  "--noise", "0.001,0.002,0.01,0.02", "--noise-seed", "4", "--delay", "1")
    p = s["plant"]
    assert (p["kind"], p["plant"], p["urdf"], p["nstep"]) == ("mujoco", "mujoco", project_urdf("cartpole"), 5)
    assert p["scale_mass"] == {"pole": 1.2} and p["damping"] == {"hinge": 0.01}
    assert (p["noise"], p["noise_seed"], p["delay"]) == ([0.001, 0.002, 0.01, 0.02], 4, 1)
    assert s["status"] == "completed" and s["control_steps"] == 40


def test_run_cartpole_plant_defaults_and_the_paper_setting(tmp_path):
    p = _run_json(tmp_path)["plant"]
    assert (p["kind"], p["scheme"], p["substeps"], p["dt"]) == ("rk4", "rk4", 5, pytest.approx(0.001))
    assert (p["noise"], p["delay"]) == (None, 0) and not p.get("controller_model")
    own = _run_json(tmp_path, "--plant", "model", "--noise", "0.01")["plant"]
    assert own["kind"] == "model" and own["controller_model"] and own["scheme"] == "euler"
    assert own["noise"] == [0.01] * 4  # one value: every tangent coordinate
    sub = _run_json(tmp_path, "--plant-substeps", "2")["plant"]
    assert sub["substeps"] == 2 and sub["dt"] == pytest.approx(0.0025)
    paper = _run_json(tmp_path, "--paper", "--no-generated")
    assert paper["paper_setting"] is True
    assert paper["params"] == CartPoleParams.paper(duration=0.2, generated=False).as_dict()
    assert _run_json(tmp_path)["paper_setting"] is False


def test_paper_selects_the_paper_setting(tmp_path, monkeypatch):
    monkeypatch.setattr(CartPoleParams, "paper", classmethod(lambda cls, **changes: cls(**{"gamma": 0.0042, **changes})))
    assert _run_json(tmp_path, "--paper")["params"]["gamma"] == 0.0042
    assert _run_json(tmp_path)["params"]["gamma"] == CartPoleParams().gamma


def test_run_cartpole_prints_the_plant(capsys):
    main(["run", "cartpole", "--duration", "0.05", "--plant-substeps", "2", "--delay", "2"])
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("plant")]
    assert len(line) == 1 and "by RK4, 2 steps of 2.5 ms per period" in line[0] and "delay 2 periods" in line[0]


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--plant", "euler"], "invalid choice: 'euler'"),
        (["--plant-mass-scale", "polee=1.2"], "link 'polee' is not in the model; valid links:"),
        (["--plant-mass-scale", "pole"], "--plant-mass-scale = 'pole' is invalid; expected LINK=NUMBER"),
        (["--plant-mass-scale", "pole=-1"], "scale_mass['pole'] = -1.0"),
        (["--plant-damping", "hing=0.1"], "joint 'hing' is not in the model"),
        (["--plant", "model", "--plant-mass-scale", "pole=1.2"], "plant = 'model' is invalid"),
        (["--noise", "0.1,0.2,0.3"], "noise (tangent-space standard deviations) has shape (3,); expected (4,)"),
        (["--noise", "-0.1"], "standard deviations must be finite and >= 0"),
        (["--noise", "a,b"], "not comma-separated numbers"),
        (["--delay", "1.5"], "'1.5' is not an integer"),
        (["--delay", "-1"], "must be >= 0"),
        (["--plant-substeps", "0"], "must be >= 1"),
    ],
)
def test_bad_plant_options_are_one_line_errors(capsys, argv, fragment):
    assert main(["run", "cartpole", "--duration", "0.02", "--quiet", *argv]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and fragment in err[0], err


def test_urdf_command_takes_the_plant_options(tmp_path):
    pytest.importorskip("mujoco")
    out = tmp_path / "u.json"
    main(["urdf", "cartpole", "--actuated", "slider", "--duration", "0.1", "--plant", "mujoco", "--noise", "0.001",
          "--delay", "1", "--json", str(out), "--quiet"])
    p = json.loads(out.read_text())["plant"]
    assert (p["kind"], p["noise"], p["delay"], p["urdf"]) == ("mujoco", [0.001] * 4, 1, project_urdf("cartpole"))
