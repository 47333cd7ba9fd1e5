"""What CI relies on: ``.ci/run``'s native check fails unless every module loads, it runs the README's
test command and the shared Chromium lookup, and the skip policy of ``tests/conftest.py``
turns an unexpected skip into a failure."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import pytest

from nvc_pin.backends.native import BUILT_AGAINST_OTHER_PIN, DISABLED, FAILED, NO_TOOLCHAIN, NOT_BUILT, OK, module_names
from nvc_pin.backends.native.__main__ import exit_status

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the step of .ci/run that fails when a compiled module did not build at install or does not load
NATIVE_CHECK = "python -m nvc_pin.backends.native --require"


def _ci_lines() -> list[str]:
    with open(os.path.join(ROOT, ".ci", "run"), encoding="utf-8") as fh:
        return [line.strip() for line in fh if line.strip() and not line.lstrip().startswith("#")]


def _run(cmd: list[str], env: dict, cwd: str = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout, check=False)


def _env(**changes: str | None) -> dict:
    env = dict(os.environ)
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


# ------------------------------------------------------------------ the native check
def test_ci_runs_the_native_check_as_a_step_that_can_fail():
    lines = _ci_lines()
    assert NATIVE_CHECK in lines  # a line of its own: no "|| ...", set -e stops the run on failure
    assert lines.index(NATIVE_CHECK) < next(i for i, ln in enumerate(lines) if "python -m pytest" in ln)
    assert "set -euo pipefail" in lines


def test_the_check_passes_when_every_module_loads():
    """The modules that the install built (``.ci/run``'s ``pip install`` has just built them)."""
    out = _run([sys.executable, *NATIVE_CHECK.split()[1:]], _env(NVC_PIN_NATIVE=None))
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count(f"[{OK}]") == len(module_names())


def test_modules_turned_off_are_not_an_error_but_are_with_require():
    """``NVC_PIN_NATIVE=0`` is not an error for a user (exit 0), but it is with ``--require`` (CI)."""
    env = _env(NVC_PIN_NATIVE="0")
    plain = _run([sys.executable, "-m", "nvc_pin.backends.native"], env)
    assert plain.returncode == 0, plain.stdout + plain.stderr
    assert plain.stdout.count(f"[{DISABLED}]") == len(module_names())
    assert _run([sys.executable, "-m", "nvc_pin.backends.native", "--require"], env).returncode == 1


@pytest.mark.parametrize("kinds, require, expected", [
    ([OK, OK], False, 0), ([OK, OK], True, 0),
    ([OK, FAILED], False, 1), ([OK, FAILED], True, 1),
    ([OK, NO_TOOLCHAIN], False, 0), ([OK, NO_TOOLCHAIN], True, 1),
    ([DISABLED, DISABLED], False, 0), ([DISABLED, DISABLED], True, 1),
    ([OK, BUILT_AGAINST_OTHER_PIN], False, 1), ([OK, NOT_BUILT], False, 1),
])
def test_exit_status(kinds, require, expected):
    statuses = {f"m{i}": {"kind": kind} for i, kind in enumerate(kinds)}
    assert exit_status(statuses, require) == expected


# ------------------------------------------------------------------ the README's command, the browser
def test_ci_runs_the_readme_test_command_and_the_shared_browser_lookup():
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        readme = fh.read()
    setup = readme.split("## Set up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)\n```", setup, re.S)
    assert len(commands) == 2
    test_command = commands[1].removeprefix(". .venv/bin/activate && ")
    assert test_command.endswith("python -m pytest -q -rs")
    lines = _ci_lines()
    assert test_command in [ln.replace("pip install -q ", "pip install ") for ln in lines]  # a quiet pip only
    assert "python -m nvc_pin.viz.browser" in lines  # fails the run when no Chromium was found or installed
    assert not [ln for ln in lines if "command -v chromium" in ln or "/usr/bin/chromium" in ln]


# ------------------------------------------------------------------ the skip policy
SAMPLE_CONFTEST = "from tests.conftest import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401\n"
SAMPLE_TESTS = textwrap.dedent('''
    import pytest

    from tests.conftest import NativeMissing


    def test_plain_skip():
        pytest.skip("a dependency is missing")


    def test_native_skip():
        raise NativeMissing("euler_sweeps", "not built")


    def test_passes():
        pass
''')


def _sample_session(folder, files: dict[str, str], **env: str | None) -> subprocess.CompletedProcess:
    """``python -m pytest -rs`` on ``files`` (written into ``folder``) under the suite's skip hooks."""
    for name, text in {"conftest.py": SAMPLE_CONFTEST, **files}.items():
        (folder / name).write_text(text)
    environment = _env(PYTHONPATH=ROOT, **env)
    return _run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", str(folder)], environment,
                cwd=str(folder))


def test_ci_fails_on_an_unexpected_skip(tmp_path):
    out = _sample_session(tmp_path, {"test_sample.py": SAMPLE_TESTS}, CI="true", NVC_PIN_NATIVE=None)
    assert out.returncode == 1
    assert "2 failed, 1 passed" in out.stdout
    assert "unexpected skip in CI: a dependency is missing" in out.stdout
    assert "only NVC_PIN_NATIVE=0 allows this skip" in out.stdout


def test_ci_allows_compiled_module_skips_only_with_native_off(tmp_path):
    out = _sample_session(tmp_path, {"test_sample.py": SAMPLE_TESTS}, CI="true", NVC_PIN_NATIVE="0")
    assert out.returncode == 1
    assert "1 failed, 1 passed, 1 skipped" in out.stdout  # the plain skip still fails
    assert "NativeMissing: needs the compiled module euler_sweeps: not built" in out.stdout  # -rs


def test_outside_ci_a_skip_stays_a_skip(tmp_path):
    out = _sample_session(tmp_path, {"test_sample.py": SAMPLE_TESTS}, CI=None)
    assert out.returncode == 0
    assert "1 passed, 2 skipped" in out.stdout


def test_ci_fails_on_a_module_skipped_at_collection(tmp_path):
    module = 'import pytest\n\npytest.skip("no browser", allow_module_level=True)\n\n\ndef test_x():\n    pass\n'
    out = _sample_session(tmp_path, {"test_module.py": module}, CI="true")
    assert out.returncode not in (0, 5), out.stdout
    assert "unexpected skip in CI: no browser" in out.stdout
