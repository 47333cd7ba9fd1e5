"""Bad input across the public API gives its typed error with a useful message.

Each row of ``CASES`` is one kind of bad input: the call, the exact exception class, and
substrings the message must hold (what was given and what would be valid). The command
line turns the same errors into one line on stderr and exit status 2, no traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nvc_pin.control import NVC
from nvc_pin.dynamics.discretization import make_discretization
from nvc_pin.exceptions import (
    InvalidLimits,
    InvalidParameter,
    InvalidWeights,
    JointNotFound,
    NonFiniteError,
    NvcError,
    RobotNotFound,
    ShapeError,
    URDFError,
)
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import ModelPlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, cartpole_robot

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

FLOATING_URDF = """<?xml version="1.0"?>
<robot name="box_on_arm">
  <link name="base"><inertial><mass value="1.0"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 0.2"/><mass value="0.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="5"/></joint>
</robot>
"""

# small versions of the Table II cart-pole: 10 steps of 10 ms
PARAMS = CartPoleParams(horizon=0.1, ts=0.01)


@pytest.fixture(scope="module")
def robot():
    return cartpole_robot(20.0)


@pytest.fixture(scope="module")
def problem(robot):
    return cartpole_problem(PARAMS, robot)


@pytest.fixture(scope="module")
def floating():
    return Robot.from_urdf_string(FLOATING_URDF, floating_base=True)


def _x0(robot):
    return robot.state({"hinge": 0.3})


def _U(problem):
    return np.zeros((problem.N, problem.robot.nu))


def _nvc(problem, **kw):
    return NVC(problem, **kw)


def _unnormalised(robot):
    x = _x0(robot)
    x[1:3] *= 1.5  # (cos, sin) of the hinge off the unit circle
    return x


def _bad_quaternion(floating):
    x = floating.neutral_state()
    x[3:7] = [0.5, 0.5, 0.5, 0.9]
    return x


def _cli(*argv):
    from nvc_pin.cli.main import main

    return main(list(argv))


# id -> (call(robot, problem, floating), error class, substrings of the message)
CASES = {
    "unknown actuated joint": (
        lambda r, p, f: Robot.from_urdf(project_urdf("cartpole"), ["elbow"]),
        JointNotFound,
        ["'elbow'", "slider", "hinge"],
    ),
    "unknown joint in state()": (
        lambda r, p, f: r.state({"knee": 0.1}),
        JointNotFound,
        ["'knee'", "slider", "hinge"],
    ),
    "unknown example robot": (
        lambda r, p, f: Robot.from_example_robot_data("r2d2"),
        RobotNotFound,
        ["'r2d2'", "ur5", "panda"],
    ),
    "missing URDF file": (
        lambda r, p, f: Robot.from_urdf("/no/such/robot.urdf"),
        URDFError,
        ["/no/such/robot.urdf", "no such file"],
    ),
    "URDF not XML": (
        lambda r, p, f: Robot.from_urdf_string("robot { joint }"),
        URDFError,
        ["<string>", "malformed XML"],
    ),
    "URDF NaN mass": (
        lambda r, p, f: Robot.from_urdf_string(FLOATING_URDF.replace('value="0.5"', 'value="nan"')),
        URDFError,
        ["'arm'", "mass nan", "finite"],
    ),
    "URDF unparsable origin": (
        lambda r, p, f: Robot.from_urdf_string(FLOATING_URDF.replace('xyz="0 0 0.2"', 'xyz="0 zero 0.2"')),
        URDFError,
        ["'arm'", "'0 zero 0.2'", "3 finite numbers"],
    ),
    "x0 wrong size": (
        lambda r, p, f: p.cost(np.zeros(4), _U(p)),
        ShapeError,
        ["x0", "(4,)", "(5,)"],
    ),
    "x0 NaN": (
        lambda r, p, f: p.cost(np.full(5, np.nan), _U(p)),
        NonFiniteError,
        ["x0", "NaN", "finite"],
    ),
    "x0 cos/sin not unit": (
        lambda r, p, f: p.cost(_unnormalised(r), _U(p)),
        InvalidParameter,
        ["x0", "cos^2 + sin^2 = 1"],
    ),
    "x0 quaternion not unit": (
        lambda r, p, f: f.validate_state(_bad_quaternion(f)),
        InvalidParameter,
        ["x0", "unit quaternions"],
    ),
    "U wrong shape": (
        lambda r, p, f: p.value_and_gradient(_x0(r), np.zeros((p.N + 1, 1))),
        ShapeError,
        ["U", "(11, 1)", "(10, 1)"],
    ),
    "U NaN": (
        lambda r, p, f: p.value_and_gradient(_x0(r), np.full((p.N, 1), np.nan)),
        NonFiniteError,
        ["U", "NaN"],
    ),
    "U not numeric": (
        lambda r, p, f: p.cost(_x0(r), [["a"]] * p.N),
        ShapeError,
        ["U", "numeric"],
    ),
    "Q wrong shape": (
        lambda r, p, f: QuadraticCost(r, Q=np.ones(3)),
        ShapeError,
        ["Q", "(3,)", "(4,)", "(4, 4)"],
    ),
    "Q not PSD": (
        lambda r, p, f: QuadraticCost(r, Q=[1.0, -2.0, 1.0, 1.0]),
        InvalidWeights,
        ["Q", "positive semi-definite", "-2"],
    ),
    "Q not symmetric": (
        lambda r, p, f: QuadraticCost(r, Q=np.eye(4) + np.triu(np.ones((4, 4)), 1)),
        InvalidWeights,
        ["Q", "symmetric"],
    ),
    "x_goal wrong size": (
        lambda r, p, f: QuadraticCost(r, Q=1.0, x_goal=[0.0, 1.0]),
        ShapeError,
        ["x_goal", "(2,)", "(5,)"],
    ),
    "R negative": (
        lambda r, p, f: _nvc(p, R=-0.2),
        InvalidWeights,
        ["R", "positive semi-definite", "-0.2"],
    ),
    "R singular": (
        lambda r, p, f: _nvc(p, R=0.0),
        InvalidWeights,
        ["R", "positive definite", "[[0.0]]"],
    ),
    "gamma zero": (
        lambda r, p, f: _nvc(p, gamma=0.0),
        InvalidParameter,
        ["gamma = 0.0", "> 0"],
    ),
    "gamma negative": (
        lambda r, p, f: _nvc(p, gamma=-1.0),
        InvalidParameter,
        ["gamma = -1.0", "> 0"],
    ),
    "k = 1": (
        lambda r, p, f: _nvc(p, k=1.0),
        InvalidParameter,
        ["k = 1.0", "(0, 1)"],
    ),
    "k not a number": (
        lambda r, p, f: _nvc(p, k="half"),
        InvalidParameter,
        ["k = 'half'", "(0, 1)"],
    ),
    "u_min > u_max (controller)": (
        lambda r, p, f: _nvc(p, u_min=5.0, u_max=-5.0),
        InvalidLimits,
        ["u_min=[5.0]", "u_max=[-5.0]"],
    ),
    "u_min > u_max (robot)": (
        lambda r, p, f: Robot.from_urdf(project_urdf("cartpole"), ["slider"], u_min=3.0, u_max=1.0),
        InvalidLimits,
        ["u_min=[3.0]", "u_max=[1.0]"],
    ),
    "NaN limit": (
        lambda r, p, f: _nvc(p, u_min=np.nan),
        InvalidLimits,
        ["NaN", "u_min=[nan]"],
    ),
    "limits wrong size": (
        lambda r, p, f: _nvc(p, u_min=[-1.0, -2.0]),
        ShapeError,
        ["u_min", "(2,)", "(1,)"],
    ),
    "horizon not a multiple of dt": (
        lambda r, p, f: ControlProblem(r, p.cost_model, horizon=0.105, dt=0.01),
        InvalidParameter,
        ["horizon / dt", "10.5", "whole number"],
    ),
    "cost of another robot": (
        lambda r, p, f: ControlProblem(r, QuadraticCost(f, Q=1.0), horizon=0.1, dt=0.01),
        InvalidParameter,
        ["'box_on_arm' (nq=8, nv=7, nu=1)", "'cartpole' (nq=3, nv=2, nu=1)"],
    ),
    "cost without the Cost contract": (
        lambda r, p, f: ControlProblem(r, object(), horizon=0.1, dt=0.01),
        InvalidParameter,
        ["a object", "nvc_pin.ocp.Cost"],
    ),
    "dt zero": (
        lambda r, p, f: ControlProblem(r, p.cost_model, horizon=0.1, dt=0.0),
        InvalidParameter,
        ["dt = 0.0", "> 0"],
    ),
    "dt negative (discretization)": (
        lambda r, p, f: make_discretization(r, -0.01),
        InvalidParameter,
        ["dt = -0.01", "> 0"],
    ),
    "unknown scheme": (
        lambda r, p, f: ControlProblem(r, p.cost_model, horizon=0.1, dt=0.01, scheme="leapfrog"),
        InvalidParameter,
        ["'leapfrog'", "euler", "rk4"],
    ),
    "unknown saturation": (
        lambda r, p, f: _nvc(p, saturation="squash"),
        InvalidParameter,
        ["'squash'", "clip", "stretch", "scale", "qp"],
    ),
    "unknown variant": (
        lambda r, p, f: _nvc(p, variant="dual"),
        InvalidParameter,
        ["'dual'", "'update'", "'control'"],
    ),
    "unknown alpha": (
        lambda r, p, f: _nvc(p, alpha="eq99"),
        InvalidParameter,
        ["'eq99'", "'gamma'", "'eq16'"],
    ),
    "max_backtracks negative": (
        lambda r, p, f: _nvc(p, max_backtracks=-1),
        InvalidParameter,
        ["max_backtracks = -1", "integer >= 0"],
    ),
    "iterations not an integer": (
        lambda r, p, f: _nvc(p, iterations="many"),
        InvalidParameter,
        ["iterations = 'many'", "integer >= 1"],
    ),
    "negative duration": (
        lambda r, p, f: simulate(_nvc(p), _x0(r), -1.0),
        InvalidParameter,
        ["duration = -1.0", "> 0"],
    ),
    "duration shorter than a control period": (
        lambda r, p, f: simulate(_nvc(p), _x0(r), 0.001),
        InvalidParameter,
        ["duration = 0.001", "0.01"],
    ),
    "simulate x0 NaN": (
        lambda r, p, f: simulate(_nvc(p), np.full(5, np.nan), 0.1),
        NonFiniteError,
        ["x0"],
    ),
    "max_velocity negative": (
        lambda r, p, f: simulate(_nvc(p), _x0(r), 0.1, max_velocity=-1.0),
        InvalidParameter,
        ["max_velocity = -1.0", "> 0"],
    ),
    "plant substeps zero": (
        lambda r, p, f: ModelPlant(r, 0.01, substeps=0),
        InvalidParameter,
        ["substeps = 0", "integer >= 1"],
    ),
    "U_init wrong shape": (
        lambda r, p, f: _nvc(p, U_init=np.zeros((3, 1))),
        ShapeError,
        ["U_init", "(3, 1)", "(10, 1)"],
    ),
    "NaN angle in state()": (
        lambda r, p, f: r.state({"hinge": float("nan")}),
        NonFiniteError,
        ["position of joint 'hinge'", "finite"],
    ),
    "robot limit not numeric": (
        lambda r, p, f: Robot.from_urdf(project_urdf("cartpole"), ["slider"], u_max="lots"),
        InvalidLimits,
        ["u_max", "'lots'", "numeric"],
    ),
    "disturbance returns wrong shape": (
        lambda r, p, f: simulate(_nvc(p), _x0(r), 0.05, disturbance=lambda t, x: x[:3]),
        ShapeError,
        ["disturbance", "(3,)", "(5,)"],
    ),
}


@pytest.mark.parametrize("kind", list(CASES))
def test_bad_input_raises_typed_error_with_message(kind, robot, problem, floating):
    call, error, fragments = CASES[kind]
    with pytest.raises(NvcError) as info:
        call(robot, problem, floating)
    assert type(info.value) is error, f"{kind}: {type(info.value).__name__}: {info.value}"
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, f"{kind}: {fragment!r} not in {message!r}"


def test_there_are_at_least_25_kinds_of_bad_input():
    assert len(CASES) >= 25
    assert len({error for _, error, _ in CASES.values()}) >= 8


def test_unknown_joint_lists_every_valid_name(robot):
    with pytest.raises(JointNotFound) as info:
        robot.joint_id("elbow")
    assert info.value.name == "elbow"
    assert info.value.joints == robot.joint_names == ["slider", "hinge"]


# --------------------------------------------------------------------------- command line
CLI_BAD = {
    "negative force limit": (["run", "cartpole", "--u-max", "-1"], "--u-max"),
    "NaN angle": (["run", "cartpole", "--theta0", "nan"], "--theta0"),
    "duration not a number": (["run", "cartpole", "--duration", "ten"], "--duration"),
    "unknown saturation": (["run", "cartpole", "--saturation", "squash"], "squash"),
    "unknown system": (["run", "hexapod"], "hexapod"),
    "unknown command": (["fly"], "fly"),
    "duration below one control period": (["run", "cartpole", "--duration", "0.001", "--quiet"], "duration"),
    "zero trials": (["montecarlo", "cartpole", "--trials", "0"],
                    "argument --trials: '0' is invalid; expected an integer >= 1"),
    "output in a file, not a directory": (["montecarlo", "cartpole", "--json", "/dev/null/out.json"],
                                          "argument --json: cannot write '/dev/null/out.json': '/dev/null' is not a "
                                          "directory"),
}


def _one_line_error(stderr: str, fragment: str) -> None:
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error:" in ln]
    assert len(errors) == 1, stderr
    assert fragment in errors[0], stderr


@pytest.mark.parametrize("kind", list(CLI_BAD))
def test_cli_bad_input_exits_2_with_one_error_line(kind, capsys):
    argv, fragment = CLI_BAD[kind]
    try:
        status = _cli(*argv)
    except SystemExit as exc:  # argparse rejects bad arguments by exiting
        status = exc.code
    assert status == 2, kind
    _one_line_error(capsys.readouterr().err, fragment)


@pytest.mark.parametrize("kind", ["negative force limit", "unknown system", "duration below one control period",
                                  "output in a file, not a directory"])
def test_cli_subprocess_bad_input_no_traceback(kind):
    argv, fragment = CLI_BAD[kind]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, "-m", "nvc_pin.cli.main", *argv], capture_output=True, text=True, timeout=120, env=env, cwd=ROOT
    )
    assert proc.returncode == 2, proc.stderr
    _one_line_error(proc.stderr, fragment)
    assert proc.stdout == ""


# --------------------------------------------------------------------------- random bad input
RANDOM = settings(max_examples=40, derandomize=True, deadline=None, database=None)
_junk = st.sampled_from([np.nan, np.inf, -np.inf])


@RANDOM
@given(size=st.integers(0, 12).filter(lambda n: n != 5))
def test_random_wrong_state_size(problem, size):
    with pytest.raises(ShapeError, match=rf"x0 has shape \({size},\); expected \(5,\)"):
        problem.check_x0(np.zeros(size))


@RANDOM
@given(index=st.integers(0, 4), junk=_junk)
def test_random_nonfinite_state_entry(problem, index, junk):
    x = problem.robot.state({"hinge": 0.2})
    x[index] = junk
    with pytest.raises(NonFiniteError, match="x0 holds NaN or infinite"):
        problem.check_x0(x)


@RANDOM
@given(scale=st.floats(0.0, 10.0).filter(lambda c: abs(c - 1.0) > 1e-3), theta=st.floats(-3.0, 3.0))
def test_random_unnormalised_cos_sin(problem, scale, theta):
    x = problem.robot.state({"hinge": theta})
    x[1:3] *= scale
    with pytest.raises(InvalidParameter, match="cos\\^2 \\+ sin\\^2 = 1"):
        problem.check_x0(x)


@RANDOM
@given(shape=st.lists(st.integers(0, 12), min_size=0, max_size=3).map(tuple).filter(lambda s: s != (10, 1)))
def test_random_wrong_control_shape(problem, shape):
    with pytest.raises(ShapeError, match=r"expected \(10, 1\)"):
        problem.check_controls(np.zeros(shape))


@RANDOM
@given(k=st.integers(0, 9), junk=_junk)
def test_random_nonfinite_control_entry(problem, k, junk):
    U = np.zeros((problem.N, 1))
    U[k, 0] = junk
    with pytest.raises(NonFiniteError, match="U holds NaN"):
        problem.value_and_gradient(problem.robot.state({"hinge": 0.2}), U)


@RANDOM
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["asymmetric", "indefinite"]))
def test_random_bad_weight_matrix(robot, seed, kind):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4))
    if kind == "asymmetric":
        Q = A @ A.T + np.triu(np.full((4, 4), 0.1 + abs(rng.normal())), 1)
        match = "Q must be symmetric"
    else:
        w, V = np.linalg.eigh(A + A.T)
        w[0] = -0.1 - abs(w[0])  # at least one clearly negative eigenvalue
        Q = V @ np.diag(w) @ V.T
        match = "Q must be positive semi-definite"
    with pytest.raises(InvalidWeights, match=match):
        QuadraticCost(robot, Q=Q)


@RANDOM
@given(lo=st.floats(-50.0, 50.0), gap=st.floats(1e-9, 50.0))
def test_random_crossed_limits(problem, lo, gap):
    with pytest.raises(InvalidLimits, match="u_min <= u_max"):
        NVC(problem, u_min=lo + gap, u_max=lo)


@RANDOM
@given(gamma=st.one_of(st.floats(max_value=0.0), _junk))
def test_random_nonpositive_gamma(problem, gamma):
    with pytest.raises(InvalidParameter, match="gamma = .* is invalid; expected a finite number > 0"):
        NVC(problem, gamma=gamma)


@RANDOM
@given(k=st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0), _junk))
def test_random_k_outside_unit_interval(problem, k):
    with pytest.raises(InvalidParameter, match=r"k = .* is invalid; expected a number in \(0, 1\)"):
        NVC(problem, k=k)


@RANDOM
@given(steps=st.integers(1, 50), frac=st.floats(0.01, 0.99))
def test_random_horizon_not_multiple_of_dt(robot, problem, steps, frac):
    with pytest.raises(InvalidParameter, match="horizon / dt"):
        ControlProblem(robot, problem.cost_model, horizon=(steps + frac) * 0.01, dt=0.01)
