"""The command line: each documented command runs, writes what it says, and reports user
errors in one line with exit status 2."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import pytest

from nvc_pin.backends import native
from nvc_pin.cli import main as cli_main
from nvc_pin.cli.arguments import OUTPUT_OPTIONS
from nvc_pin.cli.main import build_parser, main
from nvc_pin.control import NVCSettings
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


def test_bench_cartpole_without_the_repository_peer_skips_crocoddyl_and_says_why(tmp_path, capsys, monkeypatch):
    """An installed wheel has no benchmarks/peers/: the Crocoddyl row is skipped with the reason, and
    an explicit --crocoddyl-python is a one-line error."""
    from nvc_pin.experiments.bench import peer

    monkeypatch.setattr(peer, "PEERS_DIR", tmp_path / "no-peers")
    assert main(["bench", "cartpole", "--duration", "0.1", "--rounds", "1", "--controllers", "nvc"]) == 0
    out = capsys.readouterr().out
    assert "(Crocoddyl not run: the Crocoddyl peer's runner" in out and "source repository" in out
    assert main(["bench", "cartpole", "--crocoddyl-python", sys.executable, "--quiet"]) == 2
    assert "benchmarks/peers" in capsys.readouterr().err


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
    monkeypatch.setattr(CartPoleParams, "paper",
                        classmethod(lambda cls, **changes: cls(**{"nvc": NVCSettings.robust(gamma=0.0042), **changes})))
    assert _run_json(tmp_path, "--paper")["params"]["nvc"]["gamma"] == 0.0042
    assert _run_json(tmp_path)["params"]["nvc"] == CartPoleParams().nvc.as_dict()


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
        (["--delay", "-1"], "argument --delay: '-1' is invalid; expected an integer >= 0"),
        (["--plant-substeps", "0"], "argument --plant-substeps: '0' is invalid; expected an integer >= 1"),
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


# ------------------------------------------------------------------ failing early
def _subparsers(parser: argparse.ArgumentParser):
    """``(prog, subparser)`` of every leaf command (``run cartpole``, ``montecarlo``, ...)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                if any(isinstance(a, argparse._SubParsersAction) for a in sub._actions):
                    yield from _subparsers(sub)
                else:
                    yield sub.prog, sub


@pytest.fixture
def nothing_runs(monkeypatch):
    """Every command's function replaced by one that fails the test: what main() reports came
    before any command ran."""
    real = build_parser

    def parser_that_must_not_run():
        parser = real()
        for prog, sub in _subparsers(parser):
            def ran(args, prog=prog):
                raise AssertionError(f"{prog} ran")

            sub.set_defaults(func=ran)
        return parser

    monkeypatch.setattr(cli_main, "build_parser", parser_that_must_not_run)


@pytest.fixture
def unwritable_dir(tmp_path):
    """A directory this process cannot create a file in: read-only for a user; as root, who
    writes anywhere on a normal file system, /sys (sysfs refuses new files)."""
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if not os.access(folder, os.W_OK):
            yield str(folder)
        elif os.path.isdir("/sys") and _refuses_files("/sys"):
            yield "/sys"
        else:
            pytest.skip("no directory here refuses this process's files (root without /sys)")
    finally:
        folder.chmod(0o700)


def _refuses_files(folder: str) -> bool:
    try:
        with open(os.path.join(folder, "nvc_pin_probe"), "x"):
            pass
    except OSError:
        return True
    os.remove(os.path.join(folder, "nvc_pin_probe"))
    return False


#: each command that writes files, with the arguments it needs, and its output options
_WRITERS = [
    (["run", "cartpole"], ("json", "plot", "html")),
    (["run", "biped"], ("json", "plot", "html")),
    (["urdf", "ur5"], ("json", "plot", "html")),
    (["montecarlo", "cartpole"], ("json", "plot")),
    (["figure", "fig3"], ("json", "plot")),
    (["figure", "fig4a"], ("json", "plot")),
    (["sweep", "cartpole-q"], ("json", "plot")),
    (["sweep-merge", "a.json", "b.json"], ("json", "plot")),
    (["biped-starts"], ("json", "plot")),
    (["biped-pushes"], ("json", "plot")),
    (["bench", "cartpole"], ("json",)),
    (["bench", "scaling"], ("json",)),
]


@pytest.mark.parametrize("kind", ["under a file", "a directory", "no permission"])
@pytest.mark.parametrize("argv, options", _WRITERS, ids=[" ".join(a[:2]) for a, _ in _WRITERS])
def test_an_unwritable_output_fails_before_the_run(request, tmp_path, nothing_runs, capsys, argv, options, kind):
    if kind == "under a file":
        (tmp_path / "a_file").write_text("")
        path, reason = str(tmp_path / "a_file" / "no_such_dir" / "out.file"), "is not a directory"
    elif kind == "a directory":
        path, reason = str(tmp_path), "it is a directory"
    else:
        path, reason = os.path.join(request.getfixturevalue("unwritable_dir"), "out.file"), "ermission denied"
    for option in options:
        assert main([*argv, f"--{option}", path, "--quiet"]) == 2
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(err) == 1 and f"argument --{option}: cannot write {path!r}: " in err[0], err
        assert reason in err[0] and "; expected " in err[0], err
    assert not os.path.exists(path) or os.path.isdir(path)  # nothing made


def test_a_missing_output_directory_is_made_before_the_run(tmp_path):
    """``--json new/dir/out.json``: the directories are made (as mkdir -p), the file is the run's."""
    out = tmp_path / "new" / "dir" / "cp.json"
    assert main(["run", "cartpole", "--duration", "0.05", "--plant", "model", "--json", str(out), "--quiet"]) in (0, 1)
    assert json.loads(out.read_text())["duration"] == pytest.approx(0.05)


def test_every_file_option_is_checked():
    """Each option of each command that names a FILE is one of the options main() checks before
    the command runs (a command added later with another name for its output fails here)."""
    files = {(prog, a.dest) for prog, sub in _subparsers(build_parser()) for a in sub._actions if a.metavar == "FILE"}
    assert {dest for _, dest in files} <= set(OUTPUT_OPTIONS), files
    tested = {("nvc-pin " + " ".join(argv[: 2 if argv[0] == "run" else 1]), o) for argv, opts in _WRITERS for o in opts}
    assert tested <= files  # the commands above are all found


def test_the_check_leaves_no_file_behind(tmp_path, nothing_runs):
    """A new path is created and removed again; an existing file keeps its bytes and its time."""
    new, old = tmp_path / "new.json", tmp_path / "old.png"
    old.write_bytes(b"keep me")
    os.utime(old, (1_000_000_000, 1_000_000_000))
    with pytest.raises(AssertionError, match="nvc-pin montecarlo ran"):  # the check passed: the command ran
        main(["montecarlo", "cartpole", "--json", str(new), "--plot", str(old), "--quiet"])
    assert not new.exists() and old.read_bytes() == b"keep me" and old.stat().st_mtime == 1_000_000_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.png"]


def test_two_options_naming_one_file_is_an_error(tmp_path, nothing_runs, capsys):
    path = str(tmp_path / "same")
    assert main(["run", "cartpole", "--json", path, "--html", path, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--json and --html name the same file" in err[0]


#: counts and sizes that must be positive (or >= 2, >= 0), per command: (argv, option, bad value, valid)
_COUNTS = [
    (["montecarlo", "cartpole"], "--trials", "0", "an integer >= 1"),
    (["montecarlo", "cartpole"], "--trials", "-3", "an integer >= 1"),
    (["montecarlo", "cartpole"], "--jobs", "0", "an integer >= 1"),
    (["montecarlo", "cartpole"], "--jobs", "-1", "an integer >= 1"),
    (["montecarlo", "cartpole"], "--seed", "-1", "an integer >= 0"),
    (["montecarlo", "cartpole"], "--duration", "0", "a number > 0"),
    (["montecarlo", "cartpole"], "--u-max", "-20", "a number > 0"),
    (["sweep", "cartpole-q"], "--grid", "1", "an integer >= 2"),
    (["sweep", "cartpole-q"], "--grid", "0", "an integer >= 2"),
    (["sweep", "cartpole-q"], "--jobs", "0", "an integer >= 1"),
    (["sweep", "cartpole-q"], "--decades", "0", "a number > 0"),
    (["figure", "fig4a"], "--jobs", "0", "an integer >= 1"),
    (["figure", "fig3"], "--limits", "5,-1", "comma-separated numbers > 0"),
    (["figure", "fig3"], "--limit-duration", "0", "a number > 0"),
    (["biped-starts"], "--trials", "0", "an integer >= 1"),
    (["biped-starts"], "--jobs", "0", "an integer >= 1"),
    (["biped-starts"], "--seed", "-2", "an integer >= 0"),
    (["biped-starts"], "--iterations", "0", "an integer >= 1"),
    (["biped-starts"], "--angle-sigma", "-0.1", "a number >= 0"),
    (["biped-pushes"], "--phases", "0", "an integer >= 1"),
    (["biped-pushes"], "--jobs", "-4", "an integer >= 1"),
    (["biped-pushes"], "--iterations", "0", "an integer >= 1"),
    (["run", "biped"], "--iterations", "0", "an integer >= 1"),
    (["bench", "cartpole"], "--rounds", "0", "an integer >= 1"),
    (["bench", "scaling"], "--repeats", "-1", "an integer >= 1"),
    (["urdf", "ur5"], "--sweep-goals", "0", "an integer >= 1"),
]


@pytest.mark.parametrize("argv, option, value, valid", _COUNTS, ids=[f"{a[0]} {o} {v}" for a, o, v, _ in _COUNTS])
def test_a_count_out_of_range_is_a_usage_error(nothing_runs, capsys, argv, option, value, valid):
    assert main([*argv, option, value, "--quiet"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and f"argument {option}: {value!r} is invalid; expected {valid}" in err[0], err


def test_a_count_that_is_not_a_whole_number(nothing_runs, capsys):
    assert main(["montecarlo", "cartpole", "--trials", "2.5", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "argument --trials: '2.5' is not an integer; expected an integer >= 1" in err
