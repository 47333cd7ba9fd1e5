"""Every demo in demos/ runs headless with a short duration and prints what its docstring promises."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEMOS = os.path.join(ROOT, "demos")

#: demo -> (arguments of a short run, a pattern its output must hold)
CASES = {
    "reach_any_urdf.py": (["--duration", "1"], r"reached: (True|False).*compute per step"),
    "live_meshcat.py": (["--duration", "0.3", "--once", "--no-wait"],
                        r"Meshcat viewer: http://127\.0\.0\.1:\d+/static/.*played \d+ frames; the viewer is stopped"),
    "record_html.py": (["--duration", "0.5", "--out", "run.html"], r"wrote .*run\.html \(\d+\.\d MB\)"),
    "custom_cost.py": (["--duration", "0.3"], r"gradient check: largest relative error against finite differences "
                                              r"(\d\.\de-(0[7-9]|1\d)).*final distance"),
    "mujoco_plant.py": (["--duration", "0.6"], r"plant: \{'plant': 'mujoco'.*(INVERTED|not inverted)"),
    "biped_walk.py": (["--duration", "0.5", "--quiet"], r'"fell": false'),
    "legged_stand.py": (["--duration", "1.2"], r"push .* N at 0\.6 s.*stood: True; at rest: height error"),
    "legged_trot.py": (["--duration", "2"], r"trot at 0\.3 m/s.*trotted: True \(2\.00 s\); mean forward speed after 1 s "
                                             r"0\.[1-4]\d* m/s"),
}


def test_every_demo_has_a_case_and_says_what_you_see():
    demos = sorted(f for f in os.listdir(DEMOS) if f.endswith(".py"))
    assert demos == sorted(CASES)
    for name in demos:
        with open(os.path.join(DEMOS, name), encoding="utf-8") as fh:
            head = fh.read().split('"""')[1]
        assert "What you see" in head, name


@pytest.mark.parametrize("name", sorted(CASES))
def test_demo_runs_headless(name, tmp_path):
    if name in ("mujoco_plant.py", "legged_stand.py", "legged_trot.py"):
        pytest.importorskip("mujoco")
    args, pattern = CASES[name]
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    out = subprocess.run([sys.executable, os.path.join(DEMOS, name), *args], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(pattern, out.stdout, re.S), out.stdout
    if name == "record_html.py":
        html = (tmp_path / "run.html").read_text()
        assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
