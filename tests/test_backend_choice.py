"""The ``backend`` keyword of every object with a compiled path (:mod:`nvc_pin.backends.choice`): each
takes ``"auto"``, ``"python"`` and ``"compiled"`` and runs what it was asked for, refuses any other
value with :class:`~nvc_pin.exceptions.InvalidParameter`, and with its compiled modules unavailable
``"auto"`` falls back to Python while ``"compiled"`` raises
:class:`~nvc_pin.exceptions.NativeUnavailable` naming the object and the module.

Unavailable modules are simulated two ways: in this process by a ``native.load`` that returns
``None`` for them (as after a failed build), and in a fresh process by ``NVC_PIN_NATIVE=0``."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numpy as np
import pytest

from nvc_pin.backends import native
from nvc_pin.backends.choice import BACKENDS, check_backend, compiled_module, compiled_modules
from nvc_pin.exceptions import InvalidParameter, NativeUnavailable
from tests.conftest import load_robot, require_native, spy_discretizations

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: values that are not a backend (the old flag's ``True``, its name, a case slip, nothing)
BAD = [True, False, "native", "Compiled", None, 1]


@cache
def _cartpole():
    return load_robot("cartpole")


@cache
def _cartpole_problem():
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem

    return cartpole_problem(CartPoleParams(generated=False))


@cache
def _biped():
    from nvc_pin.systems.biped import model as biped

    return biped.make_robot()


def _cost(backend):
    from nvc_pin.ocp.cost import QuadraticCost

    return QuadraticCost(_cartpole(), 1.0, P=1.0, backend=backend)


def _euler(backend):
    from nvc_pin.dynamics.euler import SemiImplicitEuler

    return SemiImplicitEuler(_cartpole(), 0.01, backend=backend)


def _made_euler(backend):
    from nvc_pin.dynamics.discretization import make_discretization

    return make_discretization(_cartpole(), 0.01, "euler", backend=backend)


def _hybrid(backend):
    from nvc_pin.dynamics.hybrid import HybridDiscretization
    from nvc_pin.systems.biped import model as biped

    robot = _biped()
    return HybridDiscretization(robot, 0.01, biped.make_system(robot, 0.05, False), backend=backend)


def _biped_hybrid(backend):
    from nvc_pin.systems.biped import model as biped

    return biped.make_hybrid_discretization(_biped(), 0.01, scheme="rk4", substeps=2, backend=backend)


def _ilqr(backend):
    from nvc_pin.control.baselines.ilqr import ILQR

    return ILQR(_cartpole_problem(), u_min=-20.0, u_max=20.0, backend=backend)


def _feedback(backend):
    from nvc_pin.control.feedback_rollout import FeedbackRollout

    return FeedbackRollout(_cartpole_problem(), np.full(1, -20.0), np.full(1, 20.0), backend=backend)


def _biped_loop(backend):
    from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams

    return BipedLoop(BipedParams(backend=backend))


def _scaling(backend):
    from nvc_pin.experiments.bench.iterations import scaling_problem

    return scaling_problem(_cartpole(), 5, 0.005, backend=backend, generated=False)[0]


def _check(backend):
    from nvc_pin.checks import check_derivatives

    return check_derivatives("cartpole", backend=backend, only=["steps", "feedback"], states=1, horizon=2,
                             generated=False)


def _hybrid_check(backend):
    from nvc_pin.checks import check_derivatives

    return check_derivatives("biped", backend=backend, only=["hybrid"], states=1, horizon=2, generated=False)


def _labels(report) -> list[str]:
    return [row.quantity for row in report.rows]


class Case(NamedTuple):
    """One object with a ``backend``: ``build(backend)``, whether what was built runs compiled, the
    compiled modules it needs, and the name its :class:`NativeUnavailable` gives."""

    build: Callable
    compiled: Callable
    modules: tuple[str, ...]
    owner: str


CASES = {
    "QuadraticCost": Case(_cost, lambda c: c.native_cost_args() is not None, ("euler_sweeps",), "QuadraticCost"),
    "SemiImplicitEuler": Case(_euler, lambda d: d.uses_native, ("euler_sweeps",), "SemiImplicitEuler"),
    "make_discretization": Case(_made_euler, lambda d: d.uses_native, ("euler_sweeps",), "SemiImplicitEuler"),
    "HybridDiscretization": Case(_hybrid, lambda d: d.uses_native and d.native is not None,
                                 ("hybrid_sweeps", "euler_sweeps"), "HybridDiscretization"),
    "make_hybrid_discretization": Case(_biped_hybrid, lambda d: d.uses_native, ("hybrid_sweeps",),
                                       "HybridDiscretization"),
    "ILQR": Case(_ilqr, lambda c: c.uses_native, ("ilqr_passes",), "ILQR"),
    "FeedbackRollout": Case(_feedback, lambda f: f.uses_native_gains, ("euler_sweeps", "ilqr_passes"),
                            "FeedbackRollout"),
    "BipedParams": Case(_biped_loop, lambda loop: loop.problem.discretization.uses_native and loop.plant.uses_native,
                        ("hybrid_sweeps",), "HybridDiscretization"),
    "scaling_problem": Case(_scaling, lambda p: p.discretization.uses_native and p.backend == "compiled",
                            ("euler_sweeps",), "QuadraticCost"),
    "check_derivatives": Case(_check, lambda r: {"euler F_x (compiled)", "feedback dJ/dV (compiled)"} <= set(_labels(r)),
                              ("euler_sweeps", "ilqr_passes"), "SemiImplicitEuler|FeedbackRollout"),
    "hybrid_rows": Case(_hybrid_check, lambda r: "hybrid impact F_x (compiled)" in _labels(r), ("hybrid_sweeps",),
                        "HybridDiscretization"),
}


@pytest.fixture
def unavailable(monkeypatch):
    """``unavailable(*names)``: from now on ``native.load`` returns ``None`` for those modules, as
    after a failed build, and ``native.status`` says so; the other modules load as before."""

    def make(*names):
        load, status = native.load, native.status

        def fake_load(name="euler_sweeps"):
            return None if name in names else load(name)

        def fake_status(name="euler_sweeps"):
            if name in names:
                return {"available": False, "kind": native.FAILED, "reason": "made unavailable by the test",
                        "path": None, "log": ""}
            return status(name)

        monkeypatch.setattr(native, "load", fake_load)
        monkeypatch.setattr(native, "status", fake_status)

    return make


# ------------------------------------------------------------------ the three values
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(CASES))
def test_each_object_runs_the_backend_it_was_asked_for(name, backend):
    case = CASES[name]
    if backend != "python":
        require_native(*case.modules)
    built = case.build(backend)
    assert case.compiled(built) is (backend != "python")


@pytest.mark.parametrize("bad", BAD, ids=repr)
@pytest.mark.parametrize("name", sorted(CASES))
def test_each_object_refuses_a_value_that_is_not_a_backend(name, bad):
    with pytest.raises(InvalidParameter, match=r"backend = .* expected one of 'auto', 'python', 'compiled'") as info:
        CASES[name].build(bad)
    assert info.value.name == "backend" and info.value.value is bad


def test_the_settings_and_the_startup_take_the_three_values_and_refuse_others(monkeypatch):
    """NVCSettings and BipedParams validate when made; choose_kick hands its backend to the model of
    its predictions (seen here before the first prediction runs)."""
    from nvc_pin.control.nvc_settings import NVCSettings
    from nvc_pin.experiments.biped.params import BipedParams
    from nvc_pin.systems.biped import model as biped
    from nvc_pin.systems.biped import startup

    for backend in BACKENDS:
        assert NVCSettings(backend=backend).backend == backend
        record = BipedParams(backend=backend).record()
        assert record["backend"] == backend and "native" not in record
    for bad in BAD:
        for settings in (NVCSettings, BipedParams):
            with pytest.raises(InvalidParameter, match="backend") as info:
                settings(backend=bad)
            assert info.value.value is bad
    made = spy_discretizations(monkeypatch)

    class Stop(Exception):
        pass

    def no_controller():
        raise Stop

    robot, x0 = _biped(), biped.standing_state()
    for backend in ("python", "auto"):
        with pytest.raises(Stop):
            startup.choose_kick(no_controller, robot, x0, 0.01, 30.0, backend=backend)
    assert [d.uses_native for d in made] == [False, native.load("hybrid_sweeps") is not None]
    with pytest.raises(InvalidParameter, match="backend"):
        startup.choose_kick(no_controller, robot, x0, 0.01, 30.0, backend="native")


# ------------------------------------------------------------------ the compiled modules unavailable
@pytest.mark.parametrize("name", sorted(CASES))
def test_without_the_compiled_modules_auto_falls_back_and_compiled_raises(name, unavailable):
    case = CASES[name]
    require_native(*case.modules)  # loaded first: only the simulated loss makes them unavailable
    unavailable(*case.modules)
    assert case.compiled(case.build("auto")) is False
    assert case.compiled(case.build("python")) is False
    with pytest.raises(NativeUnavailable) as info:
        case.build("compiled")
    message = str(info.value)
    assert re.search(case.owner, message), message
    assert "backend='compiled'" in message and "python -m nvc_pin.backends.native" in message
    assert any(module in message for module in case.modules), message
    assert "made unavailable by the test" in message  # the module's own reason


def test_the_message_names_only_the_missing_module(unavailable):
    require_native("euler_sweeps", "ilqr_passes")
    unavailable("ilqr_passes")
    with pytest.raises(NativeUnavailable, match=r"^FeedbackRollout backend='compiled': the compiled module "
                                                r"ilqr_passes did not load") as info:
        _feedback("compiled")
    assert "euler_sweeps" not in str(info.value)
    unavailable("euler_sweeps", "ilqr_passes")
    with pytest.raises(NativeUnavailable, match="compiled modules euler_sweeps and ilqr_passes did not load"):
        compiled_modules("compiled", "FeedbackRollout", ["euler_sweeps", "ilqr_passes"])


def test_a_hybrid_map_without_the_euler_costate_passes(unavailable):
    """The hybrid sweeps alone: ``"auto"`` runs them with the Python costate passes (``native`` is
    ``None``), ``"compiled"`` asks for both."""
    require_native("hybrid_sweeps", "euler_sweeps")
    unavailable("euler_sweeps")
    auto = _hybrid("auto")
    assert auto.uses_native and auto.native is None
    with pytest.raises(NativeUnavailable, match=r"HybridDiscretization \(hybrid-euler\) .* euler_sweeps"):
        _hybrid("compiled")


def test_python_loads_nothing_and_rk4_has_no_compiled_backend(monkeypatch):
    from nvc_pin.dynamics.discretization import make_discretization

    def no_load(name="euler_sweeps"):
        raise AssertionError(f"backend='python' loaded {name}")

    monkeypatch.setattr(native, "load", no_load)
    assert compiled_modules("python", "x", ["euler_sweeps", "ilqr_passes"]) == [None, None]
    assert compiled_module("python", "x") is None
    assert _cost("python").native_cost_args() is None and not _euler("python").uses_native
    assert not _feedback("python").uses_native_gains and not _ilqr("python").uses_native
    assert check_backend("auto") == "auto"
    assert not make_discretization(_cartpole(), 0.01, "rk4", backend="auto").uses_native
    with pytest.raises(NativeUnavailable, match="scheme='rk4'.*no compiled sweeps"):
        make_discretization(_cartpole(), 0.01, "rk4", backend="compiled")
    with pytest.raises(InvalidParameter, match="backend"):
        make_discretization(_cartpole(), 0.01, "rk4", backend="native")


#: builds each object with "auto" and with "compiled" in a process where NVC_PIN_NATIVE=0
DISABLED_SCRIPT = """
import json
import numpy as np
from nvc_pin.control.baselines.ilqr import ILQR
from nvc_pin.control.feedback_rollout import FeedbackRollout
from nvc_pin.dynamics.euler import SemiImplicitEuler
from nvc_pin.exceptions import NativeUnavailable
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem

problem = cartpole_problem(CartPoleParams(generated=False))
robot = problem.robot
lim = np.full(1, 20.0)
objects = {
    "QuadraticCost": (lambda b: QuadraticCost(robot, 1.0, backend=b), lambda c: c.native_cost_args() is not None),
    "SemiImplicitEuler": (lambda b: SemiImplicitEuler(robot, 0.01, backend=b), lambda d: d.uses_native),
    "ILQR": (lambda b: ILQR(problem, backend=b), lambda c: c.uses_native),
    "FeedbackRollout": (lambda b: FeedbackRollout(problem, -lim, lim, backend=b), lambda f: f.uses_native_gains),
    "BipedParams": (lambda b: BipedLoop(BipedParams(backend=b)), lambda l: l.plant.uses_native),
}
out = {}
for name, (build, compiled) in objects.items():
    auto = compiled(build("auto"))
    try:
        build("compiled")
        raised = ""
    except NativeUnavailable as exc:
        raised = str(exc)
    out[name] = [auto, raised]
print(json.dumps(out))
"""


def test_nvc_pin_native_0_makes_auto_python_and_compiled_raise():
    env = dict(os.environ, NVC_PIN_NATIVE="0", PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", DISABLED_SCRIPT], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=600, check=False)
    assert out.returncode == 0, out.stderr
    results = json.loads(out.stdout.strip().splitlines()[-1])
    assert sorted(results) == ["BipedParams", "FeedbackRollout", "ILQR", "QuadraticCost", "SemiImplicitEuler"]
    for name, (auto_compiled, raised) in results.items():
        assert auto_compiled is False, name
        assert "backend='compiled'" in raised and "disabled by NVC_PIN_NATIVE=0" in raised, (name, raised)
        assert "python -m nvc_pin.backends.native" in raised, (name, raised)
