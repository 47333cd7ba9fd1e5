"""No process of nvc_pin outlives the command that started it.

The native modules are built when nvc_pin is installed; what a first run compiles is its model's
generated step (C, ``$CC``), in the foreground, the compiler a child of the run. A signal to the
run (SIGINT as Ctrl-C sends it, SIGTERM) ends it within seconds, its compiler with it; nothing
half-written is left in the cache or in the temporary folder, and the next run in the same cache
compiles the step and uses it. The interrupted runs here use a C compiler that waits before it
compiles (a script named ``cc`` that sleeps, then runs the real one), so that the signal surely
arrives while it runs; the file takes about half a minute.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from nvc_pin.backends import native

psutil = pytest.importorskip("psutil", reason="psutil (the test extra) watches the compilers")

COMPILERS = {"g++", "c++", "cc", "gcc", "cc1plus", "cc1", "as", "ld", "collect2"}


@pytest.fixture
def toolchain():
    if native.load("euler_sweeps") is None or native.load("codegen") is None:
        pytest.skip(f"the compiled modules are not loaded: {native.status('codegen')['reason']}")
    if shutil.which("cc") is None:
        pytest.skip("no C compiler cc on the PATH: no generated step is compiled here")


def _env(tmp_path) -> dict:
    """An empty cache and a temporary folder of its own; the compiled modules on."""
    (tmp_path / "cache").mkdir()
    (tmp_path / "tmp").mkdir()
    env = dict(os.environ, NVC_PIN_CACHE=str(tmp_path / "cache"), TMPDIR=str(tmp_path / "tmp"))
    for name in ("NVC_PIN_NATIVE", "NVC_PIN_GENERATED", "CC"):
        env.pop(name, None)
    return env


def _compilers_of(proc: subprocess.Popen, names=COMPILERS, timeout: float = 60.0) -> list:
    """The descendants of ``proc`` once one of ``names`` is among them (``psutil.Process`` objects)."""
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            found = parent.children(recursive=True)
            if any(p.name() in names for p in found):
                time.sleep(1.0)  # let the driver start its cc1plus
                return parent.children(recursive=True)
        except psutil.NoSuchProcess:
            pass
        time.sleep(0.1)
    out = proc.communicate()[1] if proc.poll() is not None else ""
    raise AssertionError(f"no compiler started within {timeout:.0f} s (exit {proc.poll()}): {out}")


def _alive(p) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _native_processes(cache: str) -> list[str]:
    """Command lines of processes of nvc_pin.backends.native working on ``cache``."""
    out = []
    for p in psutil.process_iter(["cmdline"]):
        cmd = " ".join(p.info["cmdline"] or [])
        try:
            if "nvc_pin.backends.native" in cmd and p.environ().get("NVC_PIN_CACHE") == cache and _alive(p):
                out.append(cmd)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return out


def _interrupt(cmd: list[str], env: dict, sig: int, names=COMPILERS) -> tuple[subprocess.Popen, str]:
    """Start ``cmd``, send ``sig`` once it compiles (one of ``names`` runs); assert that it and every
    descendant are gone and that nothing half-written is left."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        tree = _compilers_of(proc, names)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    deadline = time.monotonic() + 5.0
    while any(_alive(p) for p in tree) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [f"{p.pid} {p.name()}" for p in tree if _alive(p)]
    assert not left, f"still running after {signal.Signals(sig).name}: {left}"
    assert not _native_processes(env["NVC_PIN_CACHE"])
    cache = env["NVC_PIN_CACHE"]
    assert not [f for f in os.listdir(cache) if f.endswith((".so", ".tmp"))], os.listdir(cache)
    assert not os.listdir(env["TMPDIR"]), "the compilers' temporary files were left"
    return proc, err


#: a stand-in compiler that starts processes of its own (as g++ starts cc1plus) and writes its output slowly
FAKE = """
import sys
from nvc_pin.backends.native import children
target = sys.argv[1]
slow = ["sh", "-c", f"echo partial > {target}.tmp; sleep 60 & sleep 61 & wait"]
children.run([children.Job("fake.cpp", slow, target), children.Job("other.cpp", slow, target + "2")], parallel=2)
"""


def test_a_signal_kills_the_compilers_and_what_they_started(tmp_path):
    env = _env(tmp_path)
    target = os.path.join(env["NVC_PIN_CACHE"], "fake.so")
    for sig in (signal.SIGINT, signal.SIGTERM):
        proc, err = _interrupt([sys.executable, "-c", FAKE, target], env, sig, names={"sleep"})
        assert proc.returncode != 0, err
        assert not [f for f in os.listdir(env["NVC_PIN_CACHE"]) if f.startswith("fake")]


def _slow_cc(tmp_path) -> str:
    """A C compiler ``cc`` that sleeps 30 s before it runs the real one."""
    folder = tmp_path / "slow"
    folder.mkdir()
    script = folder / "cc"
    script.write_text(f"#!/bin/sh\nsleep 30\nexec {shutil.which('cc')} \"$@\"\n")
    script.chmod(0o755)
    return str(script)


FIRST_RUN = [sys.executable, "-m", "nvc_pin.cli.main", "run", "cartpole", "--duration", "0.5"]


def test_ctrl_c_on_a_first_run_stops_its_compiler(tmp_path, toolchain):
    env = dict(_env(tmp_path), CC=_slow_cc(tmp_path))
    proc, err = _interrupt(FIRST_RUN, env, signal.SIGINT)
    assert proc.returncode == 130, err
    assert "nvc-pin: interrupted" in err


def test_an_interrupted_first_run_is_compiled_by_the_next_run(tmp_path, toolchain):
    env = _env(tmp_path)
    proc, err = _interrupt(FIRST_RUN, dict(env, CC=_slow_cc(tmp_path)), signal.SIGTERM)
    assert proc.returncode == 128 + signal.SIGTERM, err
    out = subprocess.run(FIRST_RUN, env=env, capture_output=True, text=True, timeout=600, check=False)
    # 1: not inverted within its 0.5 s, which is not what this test looks at
    assert out.returncode in (0, 1) and "final state" in out.stdout, out.stdout + out.stderr
    assert "(generated step)" in out.stdout and "nvc_pin: compiled" in out.stderr  # the step the interrupted run did not finish
    again = subprocess.run(FIRST_RUN, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert again.returncode in (0, 1) and "(generated step)" in again.stdout
    assert "nvc_pin: compiled" not in again.stderr  # from the cache
    assert not os.listdir(env["TMPDIR"])
