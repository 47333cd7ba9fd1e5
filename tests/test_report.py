"""The results page (tools/report, run from the repository's root) from small JSON files made here, and the provenance that the
experiments' JSON writers record (nvc_pin.experiments.provenance)."""

from __future__ import annotations

import json
import math

import pytest

from nvc_pin.experiments import provenance
from nvc_pin.experiments.common import write_json
from tools import report

PROV = {"command": "nvc-pin montecarlo cartpole --trials 2 --json mc.json", "date": "2026-12-16T19:40:12+00:00",
        "machine": {"cpu": "Test CPU", "cores": 2, "system": "Linux", "load_average": [0.5, 0.4, 0.3]},
        "versions": {"nvc_pin": "0.1.0", "pinocchio": "4.1.0", "python": "3.11"}, "code_version": "abc1234",
        "native": {"euler_sweeps": "ok", "codegen": "building"}}
PLANT = {"kind": "rk4", "plant": "model", "robot": "cartpole", "scheme": "rk4", "substeps": 5, "dt": 0.001,
         "ts": 0.005, "scale_mass": {}, "damping": {}, "noise": None, "noise_seed": 0, "delay": 0}

SAMPLES = {
    "mc": {"experiment": "montecarlo", "seed": 0, "trials_per_controller": 2, "duration": 15.0, "plant": PLANT,
           "summary": {"nvc": {"trials": 2, "successes": 2, "converged_min": 1.5, "converged_max": 2.5,
                               "converged_median": 2.0, "compute_ms_median": 0.6}},
           "paper": {"nvc": {"successes": "50/50", "converged": [4.7, 10.1]}}, "provenance": PROV},
    "run": {"robot": "cartpole", "status": "completed", "duration": 15.0, "success": True, "converged_at": 1.52,
            "compute_ms_per_step": {"median": 0.63, "p90": 2.75}, "realtime_factor": 4.7, "plant": PLANT,
            "params": {"horizon": 1.0, "u_max": 20.0, "theta0": math.pi,
                       "nvc": {"gamma": 0.1, "rollout": "feedback", "iterations": 3, "iterate": "until_fit",
                               "first_step": "interpolate"}},
            "paper_setting": False, "generated_step": True, "provenance": {**PROV, "command": "nvc-pin run cartpole"}},
    "fig3": {"experiment": "fig3", "plant": PLANT,
             "summary": {"u_max": 5.0, "nvc": {"success": True, "converged_at": 6.3},
                         "sac": {"success": False, "converged_at": None},
                         "limit_search": [{"u_max": 2.0, "success": True, "converged_at": 5.8}],
                         "smallest_limit": {"u_max": 2.0, "converged_at": 5.8},
                         "limit_duration": 25.0, "paper": {"nvc_5N": "inverts"}}},
    "fig4a": {"experiment": "fig4a", "plant": PLANT,
              "summary": {"nvc": {"success": True, "converged_at": 3.4, "final_cost": 12.0, "compute_ms_median": 0.5}}},
    "sweep": {"experiment": "sweep-q", "duration": 15.0, "grid": 2, "decades": 2.0, "q_theta": [300.0, 3e6],
              "q_x": [200.0, 2e6], "plant": PLANT,
              "summary": {"nvc": {"cells": 4, "inverted": 1, "median_final_cost": 10.0}},
              "cells": [{"controller": "nvc", "i": 0, "j": 0, "success": True, "converged_at": 2.25},
                        {"controller": "nvc", "i": 0, "j": 1, "success": False, "converged_at": None}]},
    "biped": {"status": "completed", "fell": False, "duration": 30.0, "steps": 36, "distance": 16.8,
              "mean_speed": 0.56, "steady_speed": 0.58,
              "params": {"horizon": 0.7, "u_max": 30.0, "plant": "hybrid", "plant_scheme": "rk4", "plant_substeps": 2,
                         "nvc": {"gamma": 0.1, "R": 0.1, "iterations": 1}},
              "step_length": {"mean": 0.45, "std": 0.02, "n": 36}, "step_time": {"mean": float("nan"), "n": 0},
              "compute_ms_per_step": {"median": 0.9, "p90": 4.6}, "realtime_factor": 5.1,
              "realtime_factor_with_plant": 2.4, "contact": {"normal_force_N": {"min": 259.0, "max": 368.0}}},
    "pushes": {"phases": [{"phase": 0.0, "positive": {"force_N": 281.0}, "negative": {"force_N": -205.0},
                           "contiguous_range_N": [-205.0, 281.0]},
                          {"phase": 0.5, "positive": {"force_N": 50.0}, "negative": {"force_N": -100.0},
                           "contiguous_range_N": [-100.0, 50.0]}],
               "range_N": [-205.0, 281.0], "tolerated_everywhere_N": [-100.0, 50.0], "pulse_s": 0.02,
               "settle_s": 20.0, "df_N": 50.0, "params": {"horizon": 1.0, "nvc": {"iterations": 3}}},
    "starts": {"walked": 19, "trials": 20, "seed": 2, "duration_s": 30.0, "failed_xi_rad": [-0.2],
               "params": {"horizon": 1.0, "startup": "predict", "backward_steps": True, "plant": "hybrid",
                          "nvc": {"iterations": 1}},
               "runs": [{"index": 0, "xi_rad": -0.2, "walked": False, "steps": 0, "status": "fell",
                         "startup": {"kick": {"u_stance": 0.0, "u_swing": 5.0, "duration": 0.1}}}]},
    "ur5": {"robot": "ur5", "reached": True, "duration": 2.0, "final_position_error": 1e-3, "plant": PLANT,
            "compute_ms_per_step": {"median": 0.4, "p90": 0.5}, "realtime_factor": 7.0},
    "odd": {"answer": 42, "note": "a | b"},
}


@pytest.fixture
def folder(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    for name, data in SAMPLES.items():
        (results / f"{name}.json").write_text(json.dumps(data))  # NaN as Python writes it
    (results / "broken.json").write_text("{not json")
    return results


def test_each_kind_is_recognised(folder):
    kinds = {r.name: r.kind for r in report.load_results(str(folder))}
    assert kinds == {"mc": "montecarlo", "run": "cartpole-run", "fig3": "fig3", "fig4a": "fig4a", "sweep": "sweep",
                     "biped": "biped-run", "pushes": "biped-pushes", "starts": "biped-starts", "ur5": "urdf-run",
                     "odd": "other"}


def test_the_page_has_a_table_per_file_with_its_provenance(folder, tmp_path):
    out = tmp_path / "results.md"
    assert report.main([str(folder), "--out", str(out)]) == 0
    page = out.read_text()
    for kind, title in report.SECTIONS.items():
        if kind not in ("bench-cartpole", "bench-scaling"):
            assert f"## {title}" in page
    assert "Command: `nvc-pin montecarlo cartpole --trials 2 --json mc.json`" in page
    assert "Run 2026-12-16 19:40:12+00:00 on Test CPU, 2 cores, load 0.5" in page
    assert "Compiled modules not in use: codegen building" in page
    assert "| nvc | 2 of 2 | 1.50 / 2.00 / 2.50 | 0.60 | 50/50 4.7-10.1 s |" in page
    assert "Command and date: not recorded in the file" in page  # fig3 has no provenance
    assert "\\|u\\| <= 20.0 N" in page  # a pipe inside a cell does not break the table
    assert "| 300 | 2.2 | x |" in page  # the sweep's grid: converged time or x
    assert "| step time | - |" in page  # NaN statistics
    assert '<a id="biped"></a>' in page
    assert page.index("single runs") < page.index("Monte Carlo") < page.index("Biped: walking")


def test_the_readme_block_is_replaced_and_links_to_the_page(folder, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\nbefore\n\n{report.BEGIN}\nold\n{report.END}\n\nafter\n")
    out = tmp_path / "docs" / "results.md"
    out.parent.mkdir()
    report.main([str(folder), "--out", str(out), "--readme", str(readme)])
    text = readme.read_text()
    assert "old" not in text and text.startswith("# x\n\nbefore") and text.endswith("after\n")
    assert "robust setting, 20.0 N, Pinocchio's model by RK4" in text
    assert "[mc](docs/results.md#mc)" in text
    assert "| biped walk (Pinocchio by RK4), whole closed loop | real-time factor 2.40 | [biped](docs/results.md#biped) |" in text
    assert "10 tables in all" in text
    assert "-205 N to +281 N; at every phase -100 to +50 N; per phase of the cycle [N]: 0.0: -205 to +281; " \
           "0.5: -100 to +50" in text  # the push map's row: the tolerated range per phase
    assert "| biped perturbed standing starts | - (walks from rest only) | T = 1.0 s, 1 iteration per step (the " \
           "paper's loop), seed 2: 19 of 20 walk 30 s (backward steps on) |" in text
    readme.write_text("no block\n")
    with pytest.raises(SystemExit):
        report.main([str(folder), "--out", str(out), "--readme", str(readme)])


def test_the_readme_shows_the_plainest_result_of_each_experiment(folder):
    results = report.load_results(str(folder))
    noisy = dict(SAMPLES["run"], plant={**PLANT, "noise": [0.01] * 4}, converged_at=9.0)
    longer = dict(SAMPLES["run"], duration=30.0, converged_at=1.5)
    paper = dict(SAMPLES["run"], paper_setting=True, success=False, converged_at=None)
    results += [report.Result(f"{n}.json", n, d, "cartpole-run") for n, d in
                (("noisy", noisy), ("longer", longer), ("paper", paper))]
    block = report.readme_block(results)
    runs = [line for line in block.splitlines() if line.startswith("| cart-pole swing-up")]
    assert len(runs) == 2  # robust and Table II
    assert "[longer](docs/results.md#longer) (+2 more)" in runs[0]  # the plain, longest run of the robust setting
    assert "Table II setting" in runs[1] and "[paper]" in runs[1]


def test_an_empty_folder_gives_a_page_that_says_so(tmp_path):
    assert "no JSON file" in report.render_page([], "docs/results")
    assert "nothing measured yet" in report.readme_block([])


def test_write_json_records_command_date_and_machine(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.argv", ["/venv/bin/nvc-pin", "montecarlo", "cartpole", "--trials", "2"])
    path = tmp_path / "sub" / "x.json"
    write_json(str(path), {"experiment": "montecarlo"})
    prov = json.loads(path.read_text())["provenance"]
    assert prov["command"] == "nvc-pin montecarlo cartpole --trials 2"
    assert prov["date"][:4].isdigit() and "T" in prov["date"]
    assert prov["machine"]["cores"] >= 1 and prov["machine"]["cpu"]
    assert prov["versions"]["pinocchio"]
    assert prov["code_version"]


@pytest.mark.parametrize("argv, expected", [
    (["/x/bin/nvc-pin", "run", "cartpole", "--json", "a b.json"], "nvc-pin run cartpole --json 'a b.json'"),
    (["/repo/nvc_pin/cli/main.py", "sweep", "cartpole-q"], "nvc-pin sweep cartpole-q"),
    (["demos/reach_any_urdf.py", "--duration", "1"], "python demos/reach_any_urdf.py --duration 1"),
])
def test_command_line(argv, expected):
    assert provenance.command_line(argv) == expected


def test_stamp_keeps_an_existing_record():
    data = {"provenance": {"command": "kept"}}
    assert provenance.stamp(data)["provenance"] == {"command": "kept"}
    assert provenance.stamp({}, command="given")["provenance"]["command"] == "given"


def test_a_walk_with_more_iterations_says_so_and_gets_its_own_row():
    from tools.report.biped_tables import _biped_pushes_row, _biped_run_row
    from tools.report.headlines import _group
    from tools.report.results import Result

    walk = {"params": {"plant": "hybrid", "plant_scheme": "rk4", "horizon": 1.0, "nvc": {"iterations": 1}},
            "duration": 60.0, "fell": False, "steps": 80, "mean_speed": 0.6}
    more = {**walk, "params": {**walk["params"], "nvc": {"iterations": 2}}}
    assert ", 1 iteration per step (the paper's loop)," in _biped_run_row(walk)
    assert ", 2 iterations per step," in _biped_run_row(more)
    a, b = (Result(name=n, kind="biped-run", data=d, path="") for n, d in (("a", walk), ("b", more)))
    assert _group(a) != _group(b)
    pushes = {"params": {"horizon": 1.0, "nvc": {"iterations": 3}}, "range_N": [-100, 50],
              "tolerated_everywhere_N": [-50, 0], "phases": []}
    assert _biped_pushes_row(pushes).startswith("T = 1.0 s, 3 iterations per step: -100 N to +50 N")


def test_nvc_settings_are_read_from_under_nvc():
    """Results record NVC's settings under ``params["nvc"]`` (NVCSettings.as_dict); the tables and the
    README's choice of rows read them there, beside the problem's own parameters."""
    from tools.report.cartpole_tables import _cartpole_run
    from tools.report.format import params_of
    from tools.report.headlines import paper_setting

    run = SAMPLES["run"]
    assert params_of(run) == {"horizon": 1.0, "u_max": 20.0, "theta0": math.pi, **run["params"]["nvc"]}
    assert "gamma = 0.1, rollout feedback, 3 iterations (until the first-order model fits), interpolated second " \
           "candidate" in _cartpole_run(run)
    one = {**run, "params": {**run["params"], "nvc": {**run["params"]["nvc"], "iterations": 1, "iterate": "always",
                                                      "first_step": "full", "rollout": "open"}}}
    assert "rollout open, 1 iteration (always) |" in _cartpole_run(one)
    assert paper_setting(one) and not paper_setting(run)
    assert params_of({"robot": "ur5"}) == {}
