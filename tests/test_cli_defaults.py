"""What ``--help`` says an option defaults to is what the settings objects hold (the cart-pole's
presets, the biped's settings, the reach's choices), and what an option given on the command line
changes reaches the settings that run."""

from __future__ import annotations

import json
import re

import pytest

from nvc_pin.cli.main import main
from nvc_pin.control import NVCSettings
from nvc_pin.experiments.biped.params import BipedParams
from nvc_pin.systems import reach
from nvc_pin.systems.cartpole import CartPoleParams
from nvc_pin.systems.reach import settings as reach_settings

ROBUST, PAPER = CartPoleParams().nvc, CartPoleParams.paper().nvc


def help_of(argv: list[str], capsys) -> dict[str, str]:
    """``--option -> its help text`` (whitespace joined) from the ``--help`` of the command ``argv``."""
    assert main([*argv, "--help"]) == 0
    text = capsys.readouterr().out
    out = {}
    for block in re.split(r"\n(?=  -)", text):
        m = re.match(r"\s*(?:-\w, )?(--[\w-]+)", block)
        if m:
            out[m.group(1)] = " ".join(block.split())
    return out


def defaults_of(argv: list[str]):
    """The parsed options of ``argv`` with nothing else given (argparse's defaults)."""
    from nvc_pin.cli.main import build_parser

    return build_parser().parse_args(argv)


def stated(text: str, pattern: str = r"default:? ([^;),]+)") -> str:
    m = re.search(pattern, text)
    assert m, text
    return m.group(1).strip()


def test_run_cartpole_help_states_the_presets_defaults(capsys):
    h = help_of(["run", "cartpole"], capsys)
    args = defaults_of(["run", "cartpole"])
    assert float(stated(h["--gamma"])) == ROBUST.gamma == 1.0
    assert float(stated(h["--gamma"], r"; (\S+) with --paper")) == PAPER.gamma == 0.003
    assert args.gamma is None  # the preset's value applies unless given
    assert stated(h["--saturation"]) == ROBUST.saturation and args.saturation is None
    assert stated(h["--saturation"], r"; (\S+) with --paper") == PAPER.saturation
    memory = h["--no-step-memory"]
    assert ("default has no step memory" in memory) == (not ROBUST.step_memory)
    assert ("--paper has it" in memory) == PAPER.step_memory
    for option, name in (("--u-max", "u_max"), ("--duration", "duration")):
        assert float(stated(h[option])) == getattr(args, name) == getattr(CartPoleParams(), name)
        assert getattr(CartPoleParams.paper(), name) == getattr(CartPoleParams(), name)  # --paper keeps them


@pytest.mark.parametrize("argv, nvc", [([], NVCSettings.robust()), (["--paper"], NVCSettings.paper()),
                                       (["--paper", "--gamma", "0.5"], NVCSettings.paper(gamma=0.5)),
                                       (["--gamma", "0.5", "--saturation", "scale", "--no-step-memory"],
                                        NVCSettings.robust(gamma=0.5, saturation="scale"))])
def test_run_cartpole_runs_the_preset_with_the_options_given(tmp_path, argv, nvc):
    out = tmp_path / "r.json"
    main(["run", "cartpole", "--duration", "0.02", "--plant", "model", "--no-generated", "--quiet", *argv,
          "--json", str(out)])
    s = json.loads(out.read_text())
    assert s["params"]["nvc"] == nvc.as_dict() and s["saturation"] == nvc.saturation


@pytest.mark.parametrize("command", [["montecarlo", "cartpole"], ["sweep", "cartpole-q"], ["figure", "fig3"]])
def test_experiment_help_states_the_settings_defaults(capsys, command):
    h = help_of(command, capsys)
    if "--u-max" in h:
        assert float(stated(h["--u-max"])) == CartPoleParams().u_max
    on = [name for name, s in (("the default", ROBUST), ("--paper", PAPER)) if s.step_memory]
    assert f"the step memory is on with {' and '.join(on)}" in h["--no-step-memory"]


@pytest.mark.parametrize("command", [["run", "biped"], ["biped-starts"], ["biped-pushes"]])
def test_biped_help_states_the_biped_settings_defaults(capsys, command):
    h = help_of(command, capsys)
    args = defaults_of(command)
    p = BipedParams()
    assert float(stated(h["--gamma"])) == args.gamma == p.nvc.gamma == NVCSettings.biped().gamma
    assert int(stated(h["--iterations"])) == args.iterations == p.nvc.iterations == NVCSettings.biped().iterations
    assert float(stated(h["--horizon"])) == args.horizon == p.horizon


def test_biped_options_reach_the_settings():
    from nvc_pin.cli.biped import _params

    assert _params(defaults_of(["run", "biped"])).nvc == NVCSettings.biped()
    given = _params(defaults_of(["run", "biped", "--gamma", "0.2", "--iterations", "1", "--horizon", "0.7"]))
    assert given.nvc == NVCSettings.biped(gamma=0.2, iterations=1) and given.horizon == 0.7


def test_urdf_help_states_the_reach_choices(capsys):
    h = help_of(["urdf"], capsys)
    args = defaults_of(["urdf", "ur5"])
    assert (args.dt, args.horizon, args.bandwidth) == (None, None, None)  # chosen from the model
    assert stated(h["--horizon"], r"default: (\S+) / bandwidth") == f"{reach_settings.HORIZON_SPAN:g}"
    assert stated(h["--horizon"], r"within (\[[^]]+\])") == (f"[{reach_settings.HORIZON_MIN:g}, "
                                                             f"{reach_settings.HORIZON_MAX:g}]")
    assert float(stated(h["--bandwidth"])) == reach_settings.BANDWIDTH
    assert stated(h["--dt"], r"largest of (\[[^]]+\])") == str(list(reach_settings.STEP_CHOICES))
    assert float(stated(h["--duration"])) == args.duration == reach.DURATION
    assert float(stated(h["--tol"], r"\(default ([^)]+)\)")) == args.tol == reach.POSITION_TOL
    assert float(stated(h["--velocity-tol"])) == args.velocity_tol == reach.VELOCITY_TOL
