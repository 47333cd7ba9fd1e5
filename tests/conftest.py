"""Shared fixtures (robots of several kinds, fixed seeds, plants for closed loops), the compiled
modules a test needs, and the CI skip policy.

Skip policy: with ``CI=true`` a skipped test is a failure, unless

* it needs a compiled module (:func:`require_native`) and ``NVC_PIN_NATIVE=0`` turns the
  compiled modules off on purpose (the pure-Python run of ``.ci/run``), or
* it is in :data:`ALLOWED_SKIPS`, with the reason why that skip is acceptable.

Outside CI a skip stays a skip (a machine without a compiler or Chromium runs what it can);
``-rs`` lists the reasons.
"""

from __future__ import annotations

import fnmatch
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from nvc_pin.backends import native
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.sim.plants import ModelPlant

#: the repository's root: the tests of its tooling import ``tools.report`` from it (the package does not
#: ship the tooling), also under a bare ``pytest`` that does not put the working directory on the path
REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

ROBOT_NAMES = ["cartpole", "double_pendulum", "ur5", "solo12"]


def load_robot(name: str) -> Robot:
    """Cart-pole from urdf/, the rest from example-robot-data (solo12 has a free-flyer base)."""
    if name == "cartpole":
        return Robot.from_urdf(project_urdf("cartpole"), ["slider"])
    return Robot.from_example_robot_data(name, load_visuals=False)


@pytest.fixture(params=ROBOT_NAMES)
def robot(request) -> Robot:
    return load_robot(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


# ------------------------------------------------------------------ plants for closed loops
#: The simulated robots of the closed-loop tests that take the ``plant`` fixture, by name:
#: ``make(problem)`` returns what :func:`nvc_pin.sim.closed_loop.simulate` takes as ``plant=`` (an
#: object with ``step(x, u)`` over one control period), or ``None`` for the controller's own
#: discretization. A plant added here (a model mismatch, another integrator) runs in every
#: such test.
PLANTS: dict[str, Callable] = {
    "own-model": lambda problem: None,
    "rk4x5-pole1.2": lambda problem: ModelPlant(problem.robot, problem.dt, "rk4", 5, scale_mass={"pole": 1.2}),
}


class PlantCase(NamedTuple):
    """One entry of :data:`PLANTS`: ``make(problem)`` builds the plant for that problem."""

    name: str
    make: Callable


@pytest.fixture(params=sorted(PLANTS))
def plant(request) -> PlantCase:
    """Each plant of :data:`PLANTS` in turn."""
    return PlantCase(request.param, PLANTS[request.param])


# ------------------------------------------------------------------ compiled modules
class NativeMissing(pytest.skip.Exception):
    """The skip of a test that needs a compiled module which is not loaded.

    Attributes:
        native_module: the module's name (the CI skip policy looks for this attribute).
    """

    __module__ = "builtins"  # as pytest's own Skipped: the report reads "NativeMissing: ...", no module path

    def __init__(self, name: str, reason: str):
        self.native_module = name
        super().__init__(f"needs the compiled module {name}: {reason}")


def require_native(*names: str):
    """The compiled modules ``names`` (one module for one name, else a tuple), loaded.

    Raises:
        NativeMissing: (a skip) when one of them is not loaded; ``native.status(name)`` says why.
    """
    modules = []
    for name in names or ("euler_sweeps",):
        module = native.load(name)
        if module is None:
            raise NativeMissing(name, native.status(name)["reason"])
        modules.append(module)
    return modules[0] if len(modules) == 1 else tuple(modules)


# ------------------------------------------------------------------ CI skip policy
class AllowedSkip(NamedTuple):
    """A skip that a CI run accepts.

    Attributes:
        test: node id pattern (``fnmatch``), e.g. ``"tests/test_x.py::test_y*"``.
        reason: a substring of the skip's reason.
        why: why this skip is acceptable in CI (shown nowhere else: make it convincing).
    """

    test: str
    reason: str
    why: str


#: Skips that CI accepts besides the compiled-module ones under ``NVC_PIN_NATIVE=0`` (none today:
#: every test runs on every machine; tests/test_same_numbers.py checks what any machine reproduces).
ALLOWED_SKIPS: tuple[AllowedSkip, ...] = ()


def in_ci() -> bool:
    """Whether this run is CI's (``CI=true``), where an unexpected skip fails."""
    return os.environ.get("CI", "").lower() == "true"


def skip_verdict(nodeid: str, reason: str, native_module: str | None) -> str | None:
    """``None`` when CI accepts this skip, else the failure message.

    Args:
        nodeid: the skipped test (or collector); reason: the skip's message;
        native_module: the compiled module that it needs (:class:`NativeMissing`), or ``None``.
    """
    if native_module is not None and not native.enabled():
        return None
    for allowed in ALLOWED_SKIPS:
        if fnmatch.fnmatch(nodeid, allowed.test) and allowed.reason in reason:
            return None
    hint = ""
    if native_module is not None:
        hint = (f" The compiled module {native_module} must load in CI (python -m nvc_pin.backends.native --require);"
                " only NVC_PIN_NATIVE=0 allows this skip.")
    return (f"unexpected skip in CI: {reason}.{hint} Fix the cause, or add the test to ALLOWED_SKIPS in "
            "tests/conftest.py with the reason why the skip is acceptable.")


def _skip_reason(longrepr) -> str:
    """The message of a skip report (pytest stores ``(path, line, "Skipped: why")``)."""
    text = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    kind, _, message = text.partition(": ")
    return message if kind.endswith(("Skipped", "NativeMissing")) else text


def _native_module_of(excinfo) -> str | None:
    return getattr(excinfo.value, "native_module", None) if excinfo is not None else None


def _fail_unexpected_skip(report, excinfo) -> None:
    """Turn ``report`` (a skip) into a failure when CI does not accept it."""
    if not (report.skipped and in_ci()) or hasattr(report, "wasxfail"):
        return
    verdict = skip_verdict(report.nodeid, _skip_reason(report.longrepr), _native_module_of(excinfo))
    if verdict is not None:
        report.outcome = "failed"
        report.longrepr = verdict


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_unexpected_skip(outcome.get_result(), call.excinfo)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """A module skipped while it is collected (``allow_module_level``) is held to the same policy."""
    outcome = yield
    report = outcome.get_result()
    excinfo = getattr(report, "call", None)
    _fail_unexpected_skip(report, excinfo.excinfo if excinfo is not None else None)


def leaning_state(lean: float, rate: float = 0.0) -> np.ndarray:
    """The biped standing with its legs together, the stance leg leaning forward by ``lean`` [rad]
    and turning at ``rate`` [rad/s], the stance toe at the origin (our state order)."""
    x = np.zeros(10)
    x[2:4] = lean
    x[0], x[1] = np.sin(lean), np.cos(lean)
    x[7:9] = rate
    x[5], x[6] = np.cos(lean) * rate, -np.sin(lean) * rate
    return x


def twin_plan_tolerance(controller, x: np.ndarray) -> float:
    """How far the plans of NVC's two update twins may differ after one update from ``x``.

    The Python twin takes the costates from the step Jacobians, the compiled one from the generated
    step's vector-Jacobian products, so ``p`` differs by rounding: measured at most 2e-15 of its
    largest entry on the cart-pole swing-up. Eq. (8) scales ``p`` by ``gamma J R^-1``
    (``w = alpha_d R^-1 p / (1 + p^T R^-1 p)``, ``|dw/dp| <= gamma J |R^-1|``), so a plan may differ
    by up to that factor times 1e-13 of ``max |p|`` (50 times the measured rounding), plus 1e-8 of its
    own size. ``max |p|`` is taken at the kept plan of ``controller`` (the Python twin)."""
    J = controller.last_info.J_default
    sens = controller.feedback.sensitivity(x, controller.plan)
    scale = controller.settings.gamma * J * np.abs(controller.R_inv).max() * np.abs(sens.p).max()
    return 1e-8 * (1.0 + np.abs(controller.plan).max()) + 1e-13 * scale


def spy_discretizations(monkeypatch) -> list:
    """Every hybrid discretization that ``biped.make_hybrid_discretization`` builds from now on."""
    from nvc_pin.systems.biped import model as biped

    made = []
    original = biped.make_hybrid_discretization

    def spy(*args, **kwargs):
        made.append(original(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(biped, "make_hybrid_discretization", spy)
    return made
