"""The first-use build of the native modules: the module a caller needs compiles in the foreground,
the others in one background process; an accelerator is left to it and its fallback runs meanwhile.

The builds here fail on purpose (``NVC_PIN_NATIVE_BUILD_FAIL=1``: the compiler stops at once), so
the mechanics run in a second without compiling anything."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from nvc_pin.backends import native

SCRIPT = """
from nvc_pin.backends import native
print(native.load("codegen") is None, native.status("codegen")["kind"])
print(native.load("euler_sweeps") is None, native.status("euler_sweeps")["kind"])
"""


def _env(tmp_path, **changes):
    env = dict(os.environ, NVC_PIN_CACHE=str(tmp_path), NVC_PIN_NATIVE_BUILD_FAIL="1", **changes)
    env.pop("NVC_PIN_NATIVE", None)
    return env


def _wait_for_log(path, names, timeout=120.0) -> str:
    deadline = time.monotonic() + timeout
    text = ""
    while time.monotonic() < deadline:
        text = path.read_text() if path.exists() else ""
        if all(f"{n}: failed" in text for n in names):
            return text
        time.sleep(0.2)
    raise AssertionError(f"the background build did not report {names}:\n{text}")


def test_an_accelerator_is_left_to_the_background_build(tmp_path):
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=_env(tmp_path, NVC_PIN_BUILD="background"),
                         capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split("\n")
    assert lines[0] == f"True {native.BUILDING}"  # codegen: at once, the fallback runs
    assert lines[1] == f"True {native.FAILED}"  # euler_sweeps: compiled (and failed) in the foreground
    assert "compiled in the background" in out.stderr and "build.log" in out.stderr
    others = [n for n in native.module_names() if n != "euler_sweeps"]
    _wait_for_log(tmp_path / "build.log", others)  # the background build went through the others
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".so")]


def test_wait_compiles_everything_in_the_foreground(tmp_path):
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=_env(tmp_path, NVC_PIN_BUILD="wait"),
                         capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == [f"True {native.FAILED}", f"True {native.FAILED}"]
    assert not (tmp_path / "build.log").exists()  # no background build


def test_the_background_build_compiles_one_module_after_the_other(tmp_path):
    env = _env(tmp_path)
    out = subprocess.run([sys.executable, "-m", "nvc_pin.backends.native", "--background"], env=env, capture_output=True,
                         text=True, timeout=300, check=False)
    assert out.returncode == 1  # every build failed (on purpose)
    order = [line.split()[2].rstrip(":") for line in out.stdout.splitlines() if ": failed: " in line]
    expected = [n for n in native.BUILD_ORDER if n in native.module_names()]
    assert order[: len(expected)] == expected


def test_a_failed_background_build_is_reported_not_retried(tmp_path):
    env = _env(tmp_path, NVC_PIN_BUILD="background")
    subprocess.run([sys.executable, "-m", "nvc_pin.backends.native", "--background"], env=env, capture_output=True,
                   text=True, timeout=300, check=False)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300,
                         check=False)
    assert out.stdout.split("\n")[0] == f"True {native.FAILED}", out.stdout + out.stderr
    assert "compiled in the background" not in out.stderr  # a failed background build is not started again
