"""The first-use build of the native modules: every module a caller needs, the code generator too,
is compiled in the foreground when first asked for, by this process's children, and a failed build
is reported once (not retried in the same process).

The builds here fail on purpose (``NVC_PIN_NATIVE_BUILD_FAIL=1``: the compiler stops at once), so
the mechanics run in a second without compiling anything."""

from __future__ import annotations

import os
import subprocess
import sys

from nvc_pin.backends import native

SCRIPT = """
from nvc_pin.backends import native
print(native.load("codegen") is None, native.status("codegen")["kind"])
print(native.load("euler_sweeps") is None, native.status("euler_sweeps")["kind"])
print(native.load_together(["euler_sweeps", "codegen"]) == [None, None])
"""


def _env(tmp_path, **changes):
    env = dict(os.environ, NVC_PIN_CACHE=str(tmp_path), NVC_PIN_NATIVE_BUILD_FAIL="1")
    for name in ("NVC_PIN_NATIVE", "NVC_PIN_BUILD"):
        env.pop(name, None)
    env.update(changes)
    return env


def _run(args, env):
    return subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=300, check=False)


def test_every_module_compiles_in_the_foreground_once(tmp_path):
    out = _run(["-c", SCRIPT], _env(tmp_path))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:3] == [f"True {native.FAILED}", f"True {native.FAILED}", "True"]
    for name in ("codegen", "euler_sweeps"):  # compiled (and failed) once each, not again by load_together
        assert out.stderr.count(f"compiling {name}.cpp") == 1, out.stderr
    assert "background" not in out.stderr
    assert [p for p in os.listdir(tmp_path) if not p.endswith(".lock")] == []  # nothing half-written


def test_nvc_pin_build_wait_is_accepted_other_values_are_warned_about(tmp_path):
    quiet = _run(["-c", SCRIPT], _env(tmp_path, NVC_PIN_BUILD="wait"))
    assert quiet.returncode == 0 and "NVC_PIN_BUILD" not in quiet.stderr, quiet.stderr
    for value, what in (("background", "no longer exists"), ("later", "is not a valid value")):
        out = _run(["-c", SCRIPT], _env(tmp_path, NVC_PIN_BUILD=value))
        assert out.returncode == 0, out.stderr
        assert f"NVC_PIN_BUILD={value!r} {what} (valid: 'wait', or unset" in out.stderr, out.stderr
        assert out.stdout.split("\n")[0] == f"True {native.FAILED}"  # compiled in the foreground all the same


def test_the_cli_compiles_the_named_modules_and_refuses_others(tmp_path):
    env = _env(tmp_path)
    out = _run(["-m", "nvc_pin.backends.native", "--jobs", "2", "euler_sweeps", "codegen"], env)
    assert out.returncode == 1, out.stdout + out.stderr  # both failed, on purpose
    assert sorted(ln.split(":")[0] for ln in out.stdout.splitlines() if not ln.startswith(" ")) == [
        "codegen", "euler_sweeps"]
    bad = _run(["-m", "nvc_pin.backends.native", "euler", "--require"], env)
    assert bad.returncode == 2
    assert "no module 'euler'; valid: " + ", ".join(native.module_names()) in bad.stderr
    assert "--jobs 0" in _run(["-m", "nvc_pin.backends.native", "--jobs", "0"], env).stderr


def test_require_fails_on_a_failed_build(tmp_path):
    out = _run(["-m", "nvc_pin.backends.native", "--require", "ilqr_passes"], _env(tmp_path))
    assert out.returncode == 1
    assert out.stdout.startswith(f"ilqr_passes: not built [{native.FAILED}]")
    assert "NVC_PIN_NATIVE_BUILD_FAIL=1 makes this build fail on purpose" in out.stdout
