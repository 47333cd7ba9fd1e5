"""The experiment commands at tiny settings, through ``nvc_pin.cli.main``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nvc_pin.cli.main import main
from nvc_pin.control import NVCSettings
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.systems.cartpole import CartPoleParams

DUR = "0.02"  # 4 control steps: the commands, not the physics

#: whole trials for the worker-count tests: 1.5 s simulated (300 control steps) with measurement
#: noise, so that each trial's seed and its whole closed loop take part (about 0.3 s a trial here)
WHOLE = "1.5"
NOISE = "0.001,0.002,0.01,0.02"

VOLATILE = ("compute_ms_median", "compute_ms_p90")


def _load(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def _stable(trials):
    return [{k: v for k, v in t.items() if k not in VOLATILE} for t in trials]


@pytest.fixture(scope="module")
def mc_serial(tmp_path_factory):
    d = tmp_path_factory.mktemp("mc")
    args = ["montecarlo", "cartpole", "--trials", "3", "--controller", "nvc,ilqr", "--seed", "7", "--duration", WHOLE,
            "--noise", NOISE, "--quiet", "--json", str(d / "a.json"), "--plot", str(d / "a.png")]
    assert main(args + ["--jobs", "1"]) == 0
    return d, args


def test_montecarlo_writes_json_and_png(mc_serial):
    d, _ = mc_serial
    data = _load(d / "a.json")
    assert set(data["summary"]) == {"nvc", "ilqr"}
    assert data["summary"]["nvc"]["trials"] == 3 and len(data["trials"]) == 6
    thetas = [t["theta0"] for t in data["trials"] if t["controller"] == "nvc"]
    assert all(0 <= th < 6.2832 for th in thetas) and len(set(thetas)) == 3
    assert all(t["duration"] == 1.5 and t["status"] == "completed" for t in data["trials"])  # whole trials
    assert (d / "a.png").stat().st_size > 5000
    assert not (d / "a.json.partial.jsonl").exists()  # the progress log goes once the whole file is written


def _rerun(mc_serial, tmp_path, *extra) -> list[dict]:
    d, args = mc_serial
    out = tmp_path / "b.json"
    assert main([a if a != str(d / "a.json") else str(out) for a in args] + list(extra)) == 0
    return _load(out)["trials"]


def test_montecarlo_results_do_not_depend_on_the_worker_count(mc_serial, tmp_path):
    """Whole trials on three worker processes give the serial run's numbers bit for bit (JSON keeps
    every float exactly): each trial's angle and noise come from its index, not its worker."""
    d, _ = mc_serial
    assert _stable(_rerun(mc_serial, tmp_path, "--jobs", "3")) == _stable(_load(d / "a.json")["trials"])


def test_montecarlo_on_a_dask_local_cluster_gives_the_same(mc_serial, tmp_path):
    pytest.importorskip("distributed")
    d, _ = mc_serial
    dask = _rerun(mc_serial, tmp_path, "--jobs", "3", "--backend", "dask")
    assert _stable(dask) == _stable(_load(d / "a.json")["trials"])


def test_sweep_two_by_two(tmp_path):
    out = tmp_path / "s.json"
    assert main(["sweep", "cartpole-q", "--grid", "2", "--controllers", "nvc,ilqr", "--duration", DUR,
                 "--quiet", "--json", str(out), "--plot", str(tmp_path / "s.png")]) == 0
    data = _load(out)
    assert len(data["cells"]) == 8 and data["q_theta"][-1] / data["q_theta"][0] == pytest.approx(1e4)
    assert {c["controller"] for c in data["cells"]} == {"nvc", "ilqr"}
    assert (tmp_path / "s.png").stat().st_size > 5000


def test_fig3_and_fig4a(tmp_path):
    assert main(["figure", "fig3", "--duration", DUR, "--limits", "1", "--limit-duration", DUR, "--quiet",
                 "--json", str(tmp_path / "f3.json"), "--plot", str(tmp_path / "f3.png")]) == 0
    f3 = _load(tmp_path / "f3.json")
    assert [r["u_max"] for r in f3["summary"]["limit_search"]] == [1.0]
    assert np.abs(f3["runs"][0]["u"]).max() <= 5.0 + 1e-12  # either sign: |u| <= 5 N
    assert main(["figure", "fig4a", "--duration", DUR, "--quiet",
                 "--json", str(tmp_path / "f4.json"), "--plot", str(tmp_path / "f4.png")]) == 0
    f4 = _load(tmp_path / "f4.json")
    assert list(f4["summary"]) == ["nvc", "sac", "ilqr", "ilqr-unlimited"]
    assert (tmp_path / "f3.png").stat().st_size > 5000 and (tmp_path / "f4.png").stat().st_size > 5000


def test_bad_controller_name_is_one_line_error(capsys):
    assert main(["montecarlo", "cartpole", "--trials", "1", "--controller", "lqr", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nvc, sac, gd, cg, ilqr, ilqr-unlimited" in err[0]


def test_montecarlo_controller_overrides(tmp_path):
    out = tmp_path / "o.json"
    assert main(["montecarlo", "cartpole", "--trials", "1", "--controller", "sac", "--set", "gamma=1.0",
                 "--set", "nominal=plan", "--duration", DUR, "--quiet", "--json", str(out)]) == 0
    assert _load(out)["overrides"] == {"gamma": 1.0, "nominal": "plan"}
    assert main(["montecarlo", "cartpole", "--trials", "1", "--set", "gamma", "--quiet"]) == 2


def test_experiments_run_the_documented_nvc(tmp_path):
    """The experiments' NVC is ``cartpole_nvc`` with the same options (the JSON's ``params``
    describe what ran), and ``--set step_memory=false`` selects Algorithm I verbatim."""
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_controller, cartpole_nvc

    p = CartPoleParams()
    a, b = cartpole_controller("nvc", p), cartpole_nvc(p)
    assert a.settings == b.settings == p.nvc
    assert np.array_equal(a.R, b.R) and np.array_equal(a.u_max, b.u_max)
    out = tmp_path / "o.json"
    assert main(["montecarlo", "cartpole", "--trials", "1", "--set", "step_memory=false", "--duration", DUR,
                 "--quiet", "--json", str(out)]) == 0
    assert _load(out)["overrides"] == {"step_memory": False}


@pytest.mark.parametrize("argv", [["montecarlo", "cartpole", "--trials", "1"],
                                  ["sweep", "cartpole-q", "--grid", "2", "--controllers", "nvc"],
                                  ["figure", "fig4a"]])
def test_no_step_memory_is_recorded(tmp_path, argv):
    out = tmp_path / "o.json"
    assert main([*argv, "--no-step-memory", "--duration", DUR, "--quiet", "--json", str(out)]) == 0
    data = _load(out)
    assert data["params"]["nvc"]["step_memory"] is False
    plant = data["plant"]  # the default plant: RK4 with 5 substeps, not the controller's model
    assert (plant["kind"], plant["scheme"], plant["substeps"], plant["noise"], plant["delay"]) == ("rk4", "rk4", 5,
                                                                                                 None, 0)


@pytest.mark.parametrize("argv", [["montecarlo", "cartpole", "--trials", "2", "--controller", "nvc,sac"],
                                  ["sweep", "cartpole-q", "--grid", "2", "--controllers", "nvc"],
                                  ["figure", "fig4a"]])
def test_the_experiments_record_their_plant(tmp_path, argv):
    pytest.importorskip("mujoco")
    out = tmp_path / "p.json"
    assert main([*argv, "--plant", "mujoco", "--plant-mass-scale", "pole=1.2", "--noise", "0.001,0.002,0.01,0.02",
                 "--noise-seed", "3", "--delay", "1", "--paper", "--duration", DUR, "--quiet", "--json", str(out)]) == 0
    data = _load(out)
    p = data["plant"]
    assert (p["kind"], p["scale_mass"], p["noise"], p["noise_seed"], p["delay"]) == (
        "mujoco", {"pole": 1.2}, [0.001, 0.002, 0.01, 0.02], 3, 1)
    assert p["urdf"] == project_urdf("cartpole") and p["ts"] == data["params"]["ts"]
    assert data["params"] == CartPoleParams.paper().as_dict()
    if argv[0] == "montecarlo":  # one noise stream per trial, the same for every controller on that trial
        assert sorted({tuple(t["noise_seed"]) for t in data["trials"]}) == [(3, 0), (3, 1)]
        by = {(t["controller"], t["trial"]): t for t in data["trials"]}
        assert by[("nvc", 0)]["noise_seed"] == by[("sac", 0)]["noise_seed"] == [3, 0]


@pytest.mark.parametrize("argv", [["montecarlo", "cartpole", "--trials", "1"], ["figure", "fig4a"],
                                  ["sweep", "cartpole-q", "--grid", "2", "--controllers", "nvc"]])
def test_paper_selects_the_paper_setting(tmp_path, monkeypatch, argv):
    monkeypatch.setattr(CartPoleParams, "paper",
                        classmethod(lambda cls, **changes: cls(**{"nvc": NVCSettings.robust(gamma=0.0042), **changes})))
    for flag, gamma in (["--paper"], 0.0042), ([], CartPoleParams().nvc.gamma):
        out = tmp_path / "p.json"
        assert main([*argv, *flag, "--duration", DUR, "--quiet", "--json", str(out)]) == 0
        assert _load(out)["params"]["nvc"]["gamma"] == gamma


def test_an_experiment_on_its_plant_differs_from_the_model(tmp_path):
    runs = {}
    for plant in ("model", "rk4"):
        out = tmp_path / f"{plant}.json"
        assert main(["figure", "fig4a", "--duration", "0.1", "--plant", plant, "--quiet", "--json", str(out)]) == 0
        runs[plant] = {r["controller"]: r for r in _load(out)["runs"]}
    assert _load(tmp_path / "model.json")["plant"]["controller_model"] is True
    assert runs["model"]["nvc"]["final_state_paper"] != runs["rk4"]["nvc"]["final_state_paper"]


def test_sweeps_on_different_plants_do_not_merge(tmp_path):
    from nvc_pin.exceptions import InvalidParameter
    from nvc_pin.experiments.cartpole.sweep import merge_sweeps

    base = {"experiment": "sweep-q", "system": "cartpole", "grid": 2, "decades": 2.0, "duration": 1.0,
            "q_theta": [1.0, 2.0], "q_x": [1.0, 2.0], "params": {}, "summary": {"nvc": {}}, "cells": []}
    other = {**base, "summary": {"ilqr": {}}}
    assert merge_sweeps([{**base, "plant": {"kind": "rk4"}}, {**other, "plant": {"kind": "rk4"}}])["plant"] == {
        "kind": "rk4"}
    with pytest.raises(InvalidParameter, match="sweep plant"):
        merge_sweeps([{**base, "plant": {"kind": "rk4"}}, {**other, "plant": {"kind": "mujoco"}}])


def test_merged_sweeps_equal_one_sweep_of_both(tmp_path):
    from nvc_pin.exceptions import InvalidParameter
    from nvc_pin.experiments.cartpole.sweep import merge_sweeps

    files = {}
    for name in ("nvc", "ilqr", "nvc,ilqr"):
        files[name] = tmp_path / f"{name}.json"
        assert main(["sweep", "cartpole-q", "--grid", "2", "--controllers", name, "--duration", DUR, "--quiet",
                     "--json", str(files[name])]) == 0
    merged_file = tmp_path / "merged.json"
    assert main(["sweep-merge", str(files["nvc"]), str(files["ilqr"]), "--json", str(merged_file), "--quiet"]) == 0
    merged = _load(merged_file)
    merged.pop("code_version")  # stamped by the writer
    merged.pop("provenance")
    assert merged == merge_sweeps([_load(files["nvc"]), _load(files["ilqr"])])
    both = _load(files["nvc,ilqr"])
    def physics(cells):  # everything but the wall-clock times
        rows = [{k: v for k, v in c.items() if not k.startswith("compute_ms")} for c in cells]
        return sorted(rows, key=lambda c: (c["controller"], c["q_theta"], c["q_x"]))

    assert physics(merged["cells"]) == physics(both["cells"])
    for name in ("nvc", "ilqr"):
        assert merged["summary"][name]["inverted"] == both["summary"][name]["inverted"]
    with pytest.raises(InvalidParameter, match="controller"):
        merge_sweeps([_load(files["nvc"]), _load(files["nvc"])])
    assert main(["sweep-merge", str(files["nvc"]), str(files["nvc"]), "--quiet"]) == 2  # a one-line error
