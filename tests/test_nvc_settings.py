"""NVCSettings: the presets' values, changes to them, the backend's check, equality and JSON."""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np
import pytest

from nvc_pin import NVCSettings
from nvc_pin.exceptions import InvalidParameter

#: what every preset leaves at NVCSettings' defaults
UNCHANGED = {"saturation": "clip", "variant": "update", "alpha": "gamma", "dJ_min": 0.0, "qp_solver": "proxqp",
             "converged_tol": 1e-12, "backend": "auto"}

#: the NVC options CartPoleParams.paper() gave before the settings had one source (its nvc_options())
PAPER = {"R": 0.2, "gamma": 0.003, "k": 0.5, "max_backtracks": 12, "iterations": 1, "iterate": "always",
         "fit_ratio": 0.5, "first_step": "full", "step_memory": True, "grow_ratio": 0.6, "rollout": "open",
         "feedback_weight": 20.0, "gain_every": 10}
#: the NVC options of CartPoleParams() then (its defaults)
ROBUST = {"R": 0.2, "gamma": 1.0, "k": 0.5, "max_backtracks": 25, "iterations": 3, "iterate": "until_fit",
          "fit_ratio": 0.5, "first_step": "interpolate", "step_memory": False, "grow_ratio": 0.6,
          "rollout": "feedback", "feedback_weight": 20.0, "gain_every": 10}
#: BipedParams' NVC fields then (gamma, R, k, max_backtracks, iterations, step_memory), the rest NVC's defaults
BIPED = {"R": 0.1, "gamma": 0.1, "k": 0.5, "max_backtracks": 12, "iterations": 3, "iterate": "always",
         "fit_ratio": 0.5, "first_step": "full", "step_memory": False, "grow_ratio": 0.0, "rollout": "open",
         "feedback_weight": 20.0, "gain_every": 1}


@pytest.mark.parametrize(("preset", "expected"), [(NVCSettings.paper, PAPER), (NVCSettings.robust, ROBUST),
                                                  (NVCSettings.biped, BIPED)])
def test_presets_hold_the_measured_settings(preset, expected):
    """Every field of each preset, one by one, against the literal values the examples used."""
    s = preset()
    want = {**UNCHANGED, **expected}
    assert sorted(want) == sorted(f.name for f in fields(NVCSettings))
    for name, value in want.items():
        assert getattr(s, name) == value and type(getattr(s, name)) is type(value), name


def test_the_systems_hold_the_presets():
    from nvc_pin.experiments.biped.params import BipedParams
    from nvc_pin.systems.cartpole import CartPoleParams

    assert CartPoleParams().nvc == NVCSettings.robust()
    assert CartPoleParams.paper().nvc == NVCSettings.paper()
    assert BipedParams().nvc == NVCSettings.biped()
    assert CartPoleParams().nvc is not CartPoleParams().nvc  # each a fresh default


def test_a_changed_preset_keeps_the_others():
    changed = NVCSettings.robust(gamma=2.0)
    assert changed.gamma == 2.0
    assert {**changed.as_dict(), "gamma": 1.0} == NVCSettings.robust().as_dict()
    assert NVCSettings.paper(iterations=2, rollout="feedback", iterate="until_fit").as_dict() == {
        **NVCSettings.paper().as_dict(), "iterations": 2, "rollout": "feedback", "iterate": "until_fit"}
    again = changed.replace(k=0.25)
    assert (again.gamma, again.k) == (2.0, 0.25) and changed.k == 0.5  # replace makes a new one
    assert NVCSettings.of(changed, k=0.25) == again


def test_changes_are_checked():
    with pytest.raises(InvalidParameter, match="gama") as err:
        NVCSettings.robust(gama=2.0)
    assert "gamma" in err.value.valid and "backend" in err.value.valid  # the valid names listed
    with pytest.raises(InvalidParameter, match="gamma"):
        NVCSettings.paper(gamma=-1.0)
    with pytest.raises(InvalidParameter, match="k = 1.0"):
        NVCSettings.robust().replace(k=1.0)


@pytest.mark.parametrize("backend", ["auto", "python", "compiled"])
def test_backend_values(backend):
    assert NVCSettings(backend=backend).backend == backend
    assert NVCSettings.robust(backend=backend).replace(gamma=0.5).backend == backend


@pytest.mark.parametrize("bad", ["fast", "", "Compiled", "c++", None, 1, True])
def test_a_bad_backend_is_a_typed_error_naming_the_value_and_the_valid_ones(bad):
    with pytest.raises(InvalidParameter) as err:
        NVCSettings(backend=bad)
    e = err.value
    assert e.name == "backend" and e.value is bad
    assert f"backend = {bad!r}" in str(e)
    for valid in ("'auto'", "'python'", "'compiled'"):
        assert valid in str(e)
    with pytest.raises(InvalidParameter, match="backend"):
        NVCSettings.robust().replace(backend=bad)


def test_equality_and_json_with_array_options():
    R = np.diag([0.2, 0.5])
    a = NVCSettings.robust(R=R, feedback_weight=np.array([20.0, 5.0]))
    b = NVCSettings.robust(R=[[0.2, 0.0], [0.0, 0.5]], feedback_weight=[20.0, 5.0])
    assert a == b and hash(a) == hash(b)
    assert a != NVCSettings.robust(R=np.diag([0.2, 0.6]), feedback_weight=[20.0, 5.0])
    assert NVCSettings.robust(R=0.2) != NVCSettings.robust(R=[0.2])  # shapes count
    assert NVCSettings.robust() != NVCSettings.paper() and NVCSettings.robust() != "robust"
    d = a.as_dict()
    assert d["R"] == [[0.2, 0.0], [0.0, 0.5]] and d["feedback_weight"] == [20.0, 5.0]
    back = NVCSettings(**json.loads(json.dumps(d)))  # JSON-ready and complete
    assert back == a
    assert NVCSettings.robust(R=np.float64(0.3)).as_dict()["R"] == 0.3
    assert type(NVCSettings.robust(R=np.float64(0.3)).as_dict()["R"]) is float
