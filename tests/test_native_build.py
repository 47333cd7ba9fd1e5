"""The install-time build of the native modules (``setup.py``) and the check when they load.

``pip install`` compiles every module against the ``pin`` it installs and records it in
``_build_info.json``; a machine without a compiler, or a source that does not compile, still
installs (the module is left out, and said so); a module built against another ``pin`` than the
installed one is refused with how to rebuild. The builds here run ``setup.py build_ext`` with a
compiler that fails at once or is missing, so they take seconds and compile nothing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pinocchio
import pytest

from nvc_pin.backends import native

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _build(tmp_path, cxx: str) -> tuple[subprocess.CompletedProcess, dict]:
    """``setup.py build_ext`` into ``tmp_path`` with the compiler ``cxx``: its run and the build's record."""
    lib, temp = tmp_path / "lib", tmp_path / "temp"
    env = dict(os.environ, CXX=cxx)
    out = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib", str(lib), "--build-temp",
                          str(temp)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=False)
    record = lib / "nvc_pin" / "backends" / "native" / "_build_info.json"
    assert record.is_file(), out.stdout + out.stderr
    return out, json.loads(record.read_text())


def test_without_a_compiler_the_build_succeeds_and_says_so(tmp_path):
    out, info = _build(tmp_path, "no-such-compiler-xyz")
    assert out.returncode == 0, out.stderr
    assert "no C++ compiler 'no-such-compiler-xyz'" in out.stderr and "pure-Python path" in out.stderr
    assert info["built"] == [] and "no C++ compiler" in info["reason"] and info["pin"] == pinocchio.__version__
    assert not list((tmp_path / "lib").rglob("*.so"))


def test_a_source_that_does_not_compile_leaves_its_module_out(tmp_path):
    failing = tmp_path / "failing-cxx"
    failing.write_text("#!/bin/sh\necho 'error: this compiler fails on purpose' >&2\nexit 1\n")
    failing.chmod(0o755)
    out, info = _build(tmp_path, str(failing))
    assert out.returncode == 0, out.stderr
    assert info["built"] == [] and sorted(info["failed"]) == native.module_names()
    assert all("did not compile: error: this compiler fails on purpose" in why for why in info["failed"].values())
    assert "module euler_sweeps is left out" in out.stderr
    assert not list((tmp_path / "lib").rglob("*.so")) and not list((tmp_path / "temp").rglob("*.tmp"))


@pytest.mark.skipif(not native.enabled(), reason="NVC_PIN_NATIVE=0: the compiled modules are off on purpose")
def test_the_installed_modules_were_built_against_the_installed_pin():
    info = native.build_info()
    assert info is not None, "nvc_pin's build did not run (pip install -e . builds the modules)"
    assert info["pin"] == pinocchio.__version__ and info["python"] == sys.version
    assert native.check_build() is None
    if info["reason"] is None:  # a machine with a compiler: every module is there and loads
        assert sorted(info["built"]) == native.module_names(), info
        assert all(native.load(name) is not None for name in native.module_names())


SCRIPT = """
import json, sys, warnings
from nvc_pin.backends import native
native.BUILD_INFO = sys.argv[1]
with open(native.BUILD_INFO, "w") as fh:
    json.dump({"pin": "3.0.0", "python": sys.version, "built": native.module_names(), "failed": {},
               "reason": None}, fh)
native.check_build.cache_clear()  # `import nvc_pin` checked the real record already
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    module = native.load("euler_sweeps")
st = native.status("euler_sweeps")
print(json.dumps({"none": module is None, "kind": st["kind"], "reason": st["reason"],
                  "warnings": [str(w.message) for w in caught]}))
"""


@pytest.mark.skipif(not native.enabled(), reason="NVC_PIN_NATIVE=0: the compiled modules are off on purpose")
def test_modules_built_against_another_pin_are_refused_with_how_to_rebuild(tmp_path):
    record = tmp_path / "_build_info.json"
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(SCRIPT), str(record)], capture_output=True,
                         text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["none"] and got["kind"] == native.BUILT_AGAINST_OTHER_PIN
    assert f"built against pin 3.0.0 on Python {sys.version.split()[0]}, but pin {pinocchio.__version__}" in got["reason"]
    assert "pip install --no-build-isolation" in got["reason"]
    assert any("pip install --no-build-isolation" in w for w in got["warnings"])


def test_the_status_command_names_the_valid_modules():
    out = subprocess.run([sys.executable, "-m", "nvc_pin.backends.native", "nope"], capture_output=True, text=True,
                         timeout=120, check=False)
    assert out.returncode == 2
    assert "no module 'nope'; valid: " + ", ".join(native.module_names()) in out.stderr
