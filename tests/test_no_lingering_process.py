"""No process of nvc_pin outlives the command that started it.

A first run in an empty cache compiles its native modules in the foreground, the compilers as
children of the run. A signal to the run (SIGINT as Ctrl-C sends it, SIGTERM) ends it within
seconds, its compilers with it; nothing half-written is left in the cache or in the temporary
folder, and the next run in the same cache compiles the module and loads it.

These tests compile for real (an empty ``NVC_PIN_CACHE``): the interrupted ones for a few seconds
each, the last one ``ilqr_passes``, one of the quickest modules to compile (one to two minutes of
one core); the file takes about two minutes. They are skipped with the reason where nothing can be
compiled (no compiler on the PATH, no headers) or ``NVC_PIN_NATIVE=0``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from nvc_pin.backends import native
from nvc_pin.backends.native.toolchain import find_prefix

psutil = pytest.importorskip("psutil", reason="psutil (the test extra) watches the compilers")

#: one of the quickest modules to compile (BUILD_SECONDS: ilqr_passes 70 s, euler_sweeps 80 s, codegen
#: 130 s of an idle core, the hybrid sweeps six minutes; measured here, on a 2-core AMD EPYC that other
#: work kept busy: ilqr_passes 142 s and euler_sweeps 122 s of CPU, this file's last test 106-109 s)
QUICKEST = "ilqr_passes"
COMPILERS = {"g++", "c++", "cc", "gcc", "cc1plus", "cc1", "as", "ld", "collect2"}


@pytest.fixture
def toolchain():
    if not native.enabled():
        pytest.skip("NVC_PIN_NATIVE=0: nothing is compiled on purpose")
    problem = native.missing_toolchain(find_prefix())
    if problem is not None:
        pytest.skip(f"nothing can be compiled here: {problem}")


def _env(tmp_path) -> dict:
    """An empty cache and a temporary folder of its own; the compiled modules on."""
    (tmp_path / "cache").mkdir()
    (tmp_path / "tmp").mkdir()
    env = dict(os.environ, NVC_PIN_CACHE=str(tmp_path / "cache"), TMPDIR=str(tmp_path / "tmp"))
    for name in ("NVC_PIN_NATIVE", "NVC_PIN_BUILD", "NVC_PIN_NATIVE_BUILD_FAIL"):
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


def test_ctrl_c_on_a_first_run_stops_its_compilers(tmp_path, toolchain):
    env = _env(tmp_path)
    cmd = [sys.executable, "-m", "nvc_pin.cli.main", "run", "cartpole", "--duration", "0.5"]
    proc, err = _interrupt(cmd, env, signal.SIGINT)
    assert proc.returncode == 130, err
    assert "nvc-pin: interrupted" in err and "compiling" in err


def test_an_interrupted_build_is_compiled_by_the_next_run(tmp_path, toolchain):
    env = _env(tmp_path)
    cmd = [sys.executable, "-m", "nvc_pin.backends.native", "--jobs", "1", QUICKEST]
    proc, err = _interrupt(cmd, env, signal.SIGTERM)
    assert proc.returncode == 128 + signal.SIGTERM, err
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith(f"{QUICKEST}: ok"), out.stdout
    script = f"from nvc_pin.backends import native; print(native.load({QUICKEST!r}) is not None)"
    loaded = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert loaded.stdout.strip() == "True", loaded.stderr
    assert "compiling" not in loaded.stderr  # from the cache
    assert not os.listdir(env["TMPDIR"])
