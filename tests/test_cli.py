"""The command line: each documented command runs, writes what it says, and reports user
errors in one line with exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from nvc_pin import native
from nvc_pin.cli import main


def test_run_cartpole_json_summary(tmp_path):
    out = tmp_path / "cp.json"
    rc = main(["run", "cartpole", "--duration", "5", "--json", str(out), "--quiet"])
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
        ["urdf", "double_pendulum", "--actuated", "joint1", "--start-q", "3.14159,0", "--goal-q", "3.64159,-0.5"],
        ["urdf", "ur5", "--goal-q", "0.5,-1.0,1.0,0,0.5,0"],
    ],
)
def test_urdf_command_reaches_the_goal_and_records_it(tmp_path, argv):
    out, html = tmp_path / "u.json", tmp_path / "u.html"
    rc = main(argv + ["--json", str(out), "--html", str(html), "--quiet"])
    s = json.loads(out.read_text())
    assert rc == 0 and s["reached"], s["final_position_error"]
    assert s["final_position_error"] < 0.05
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
    proc = subprocess.run([sys.executable, "-m", "nvc_pin.cli", *argv, "--quiet"], capture_output=True, text=True,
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
    assert set(res["controllers"]) == {"nvc", "nvc-verbatim", "ilqr", "nvc@pinocchio", "ilqr@pinocchio"}
    for row in res["controllers"].values():
        assert row["median_ms"] > 0 and len(row["round_medians_ms"]) == 1
    gen = {n: row["generated_step"] for n, row in res["controllers"].items()}
    assert not gen["nvc@pinocchio"] and not gen["ilqr@pinocchio"]  # "@pinocchio": Pinocchio's algorithms
    if native.load() is not None:
        assert gen["nvc"] and gen["ilqr"] and gen["nvc-verbatim"]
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
