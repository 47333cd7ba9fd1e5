"""``nvc_pin.check_derivatives`` and ``nvc-pin check-derivatives``: the report, the command line, bad
input, and that the check catches one wrong Jacobian entry (changed by a factor 1 + 1e-4) and names
exactly that entry, for each kind of quantity."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nvc_pin import check_derivatives
from nvc_pin.checks import DerivativeReport
from nvc_pin.cli.main import main
from nvc_pin.control.feedback_rollout import FeedbackRollout
from nvc_pin.dynamics.continuous import Dynamics
from nvc_pin.dynamics.euler import SemiImplicitEuler
from nvc_pin.dynamics.hybrid import HybridDiscretization
from nvc_pin.exceptions import InvalidParameter, RobotNotFound, URDFError
from nvc_pin.model.robot import Robot
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.systems.legged import load_legged
from nvc_pin.systems.legged.contact import ContactModes
from nvc_pin.systems.legged.robots import QUADRUPED_FEET
from tests.conftest import load_robot

#: the factor one analytic entry is changed by
WRONG = 1.0 + 1e-4


class WrongEntry:
    """Wrap ``cls.method`` so that one entry of one returned array is multiplied by :data:`WRONG`.

    The entry is the largest of ``block`` (rows, columns of the array's last two axes) at the first
    call that ``when(self)`` accepts, then the same index at every such call (a fixed wrong entry).
    ``index`` holds it after the first call. ``take``/``put`` read and replace the array in the
    method's return value.
    """

    def __init__(self, monkeypatch, cls, method, take, put, block=(slice(None), slice(None)), when=None):
        self.index = None
        original = getattr(cls, method)

        def wrapper(obj, *args, **kwargs):
            n_events = len(getattr(obj, "events", ()))
            out = original(obj, *args, **kwargs)
            if when is not None and not when(obj, n_events):
                return out
            A = np.array(take(out), dtype=float, copy=True)
            if self.index is None:
                sub = np.abs(A[(..., *block)])
                local = np.unravel_index(int(np.argmax(sub)), sub.shape)
                starts = [b.start or 0 for b in block]
                self.index = (*local[:-2], local[-2] + starts[0], local[-1] + starts[1])
            A[self.index] *= WRONG
            return put(out, A)

        monkeypatch.setattr(cls, method, wrapper)


def _joint_coordinate(robot: Robot, i: int) -> str:
    """The joint of velocity coordinate ``i``, named from the model (independently of the checker's
    names): ``name`` or ``name[k]`` for the ``k``-th coordinate of a multi-dof joint."""
    model = robot.model
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.idx_v <= i < j.idx_v + j.nv:
            return model.names[jid] if j.nv == 1 else f"{model.names[jid]}[{i - j.idx_v}]"
    raise IndexError(i)


def _tangent(robot: Robot, i: int) -> str:
    """Tangent coordinate ``i`` of the state (2 nv): ``q:...`` then ``v:...``."""
    return f"q:{_joint_coordinate(robot, i)}" if i < robot.nv else f"v:{_joint_coordinate(robot, i - robot.nv)}"


def _row(report: DerivativeReport, quantity: str):
    (row,) = [r for r in report.rows if r.quantity == quantity]
    return row


def _names_entry(row, entry: str) -> bool:
    return row.where.split(" at state ")[0] == entry


# ------------------------------------------------------------------ the report
def test_report_of_a_correct_robot_passes_and_formats():
    report = check_derivatives("cartpole", only=["aba", "steps"], seed=3, states=2)
    assert report.passed and report.failures() == []
    assert {r.quantity for r in report.rows} >= {"aba da/dq", "aba da/du", "euler F_x (reference)", "rk4 F_u"}
    for r in report.rows:
        assert r.states == 2 and 0.0 <= r.ratio < 0.5 and r.error <= r.largest_error * (1 + 1e-12)
        assert r.tolerance > 0 and r.where.endswith(tuple(f"at state {s}" for s in range(2)))
    text = report.format()
    assert "result: PASS" in text and "aba da/dq" in text and "da/dq[a:" in text
    data = json.loads(report.to_json())
    assert data["passed"] is True and len(data["rows"]) == len(report.rows) and data["seed"] == 3


def test_the_biped_has_its_hybrid_rows():
    report = check_derivatives("biped", only=["hybrid"], states=1)
    quantities = {r.quantity for r in report.rows}
    for q in (
        "hybrid stance F_x (python)",
        "hybrid impact F_u (python)",
        "hybrid backward impact F_x (python)",
        "hybrid dJ/dU (touchdown, python)",
        "hybrid dJ/dU (backward touchdown, python)",
    ):
        assert q in quantities
    assert report.passed


# ------------------------------------------------------------------ a wrong entry is caught and named
def test_a_wrong_aba_entry_is_caught_and_named(monkeypatch):
    ur5 = load_robot("ur5")
    wrong = WrongEntry(
        monkeypatch, Dynamics, "derivatives", take=lambda out: out[1], put=lambda out, A: (out[0], A, out[2], out[3])
    )
    report = check_derivatives(ur5, only=["aba"])
    i, j = wrong.index
    row = _row(report, "aba da/dq")
    assert not row.passed and row.ratio > 100
    assert _names_entry(row, f"da/dq[a:{_joint_coordinate(ur5, i)}, q:{_joint_coordinate(ur5, j)}]"), row.where
    assert _row(report, "aba da/dv").passed and _row(report, "aba da/du").passed
    assert not report.passed and report.failures() == [row]


def test_a_wrong_reference_step_entry_is_caught_and_named(monkeypatch):
    """Solo-12: one entry of the Euler reference ``step_jacobians`` in its free-flyer block (the
    base's velocity against the base's configuration: ``F_x[v:root_joint[a], q:root_joint[b]]``)."""
    solo = load_robot("solo12")
    nv = solo.nv
    wrong = WrongEntry(
        monkeypatch,
        SemiImplicitEuler,
        "step_jacobians",
        take=lambda out: out[1],
        put=lambda out, A: (out[0], A, out[2]),
        block=(slice(nv, nv + 6), slice(0, 6)),
    )
    report = check_derivatives(solo, only=["steps"], generated=False)
    i, j = wrong.index
    row = _row(report, "euler F_x (reference)")
    assert not row.passed
    assert _names_entry(row, f"F_x[{_tangent(solo, i)}, {_tangent(solo, j)}]"), row.where
    assert [r.quantity for r in report.failures()] == ["euler F_x (reference)"]  # the sweeps do not use it


def test_a_wrong_sweep_entry_is_caught_on_every_sweep_path(monkeypatch):
    """One entry of the horizon sweep's F_x (``rollout_jacobians``: pure Python, compiled, generated)."""
    ur5 = load_robot("ur5")
    nv = ur5.nv
    wrong = WrongEntry(
        monkeypatch,
        SemiImplicitEuler,
        "rollout_jacobians",
        take=lambda out: out[1],
        put=lambda out, A: (out[0], A, out[2]),
        block=(slice(nv, None), slice(0, nv)),
    )
    report = check_derivatives(ur5, only=["steps"])
    _, i, j = wrong.index
    sweeps = [r for r in report.rows if r.quantity.startswith("euler F_x (") and "reference" not in r.quantity]
    assert len(sweeps) >= 2  # python and compiled, generated where it builds
    for row in sweeps:
        assert not row.passed and _names_entry(row, f"F_x[{_tangent(ur5, i)}, {_tangent(ur5, j)}]"), row
    assert _row(report, "euler F_x (reference)").passed


def _wrong_gradient(sol, A):
    sol.gradient = A
    return sol


def test_a_wrong_gradient_entry_is_caught_and_named(monkeypatch):
    robot = load_robot("double_pendulum")
    wrong = WrongEntry(monkeypatch, ControlProblem, "adjoint", take=lambda sol: sol.gradient, put=_wrong_gradient)
    report = check_derivatives(robot, only=["gradients"])
    k, i = wrong.index
    entry = f"dJ/dU[step {k}, u:{robot.input_names[i]}]"
    grads = [r for r in report.rows if r.quantity.startswith("dJ/dU")]
    assert len(grads) >= 3  # euler on each path, rk4
    for row in grads:
        assert not row.passed and _names_entry(row, entry), row
    assert all(r.passed for r in report.rows if r.quantity.startswith("costates"))


def test_a_wrong_feedback_gradient_entry_is_caught_and_named(monkeypatch):
    robot = load_robot("double_pendulum")
    wrong = WrongEntry(
        monkeypatch,
        FeedbackRollout,
        "adjoint",
        take=lambda out: out[0].gradient,
        put=lambda out, A: (_wrong_gradient(out[0], A), out[1]),
    )
    report = check_derivatives(robot, only=["feedback"])
    k, i = wrong.index
    rows = report.rows
    assert len(rows) == 2  # python, compiled
    for row in rows:
        assert not row.passed and _names_entry(row, f"dJ/dV[step {k}, u:{robot.input_names[i]}]"), row


def test_a_wrong_impact_step_entry_is_caught_and_named(monkeypatch):
    """One entry of the Jacobian of the step that holds a touchdown (the Python path's
    ``step_jacobians``, which its horizon sweep calls for that step too)."""
    from nvc_pin.systems.biped import model as biped

    robot = biped.make_robot()
    wrong = WrongEntry(
        monkeypatch,
        HybridDiscretization,
        "step_jacobians",
        take=lambda out: out[1],
        put=lambda out, A: (out[0], A, out[2]),
        when=lambda disc, n: len(disc.events) > n,
    )
    report = check_derivatives("biped", only=["hybrid"], states=2)
    i, j = wrong.index
    row = _row(report, "hybrid impact F_x (python)")
    assert not row.passed and _names_entry(row, f"F_x[{_tangent(robot, i)}, {_tangent(robot, j)}]"), row.where
    assert _row(report, "hybrid stance F_x (python)").passed
    assert all(r.passed for r in report.rows if r.quantity == "hybrid impact F_x (compiled)")  # its own sweep


def test_a_wrong_gradient_through_a_touchdown_is_caught_and_named(monkeypatch):
    from nvc_pin.systems.biped import model as biped

    wrong = WrongEntry(monkeypatch, ControlProblem, "adjoint", take=lambda sol: sol.gradient, put=_wrong_gradient)
    report = check_derivatives("biped", only=["hybrid"], states=2)
    k, i = wrong.index
    entry = f"dJ/dU[step {k}, u:{biped.make_robot().input_names[i]}]"
    rows = [r for r in report.rows if r.quantity.startswith("hybrid dJ/dU")]
    assert len(rows) >= 2  # forward and backward touchdown (and their compiled paths)
    for row in rows:
        assert not row.passed and _names_entry(row, entry), row
    assert all(r.passed for r in report.rows if "F_" in r.quantity)


# ------------------------------------------------------------------ the quadrupeds' legged rows
QUADRUPEDS = ["solo12", "go1"]
#: every legged group but the impulse's (see test_the_touchdown_impulse_rows_pass_on_the_quadrupeds)
LEGGED = ["contact", "legged-step", "legged-gradient", "legged-feedback"]


def _diagonal(name: str) -> str:
    feet = QUADRUPED_FEET[name]
    return f"{feet[0]}, {feet[3]}"


@pytest.mark.parametrize("name", QUADRUPEDS)
def test_the_quadrupeds_legged_rows_pass(name):
    report = check_derivatives(name, only=LEGGED, states=1)
    quantities = {r.quantity for r in report.rows}
    for label in ("4 feet", _diagonal(name)):
        assert {f"contact d{y}/d{k} ({label})" for y in ("a", "lambda") for k in ("q", "v", "tau")} <= quantities
    assert {"legged-step F_x (touchdown, step 3)", "legged-step F_u (touchdown, step 3)"} <= quantities
    assert {q.split(" (")[0] for q in quantities} >= {"legged-gradient dJ/dU", "legged-feedback dJ/dV"}
    assert len(report.rows) == 12 + 4 + 2 and all(r.states == 1 for r in report.rows)
    assert report.passed, report.format()
    assert any("contact-force terms act" in n for n in report.notes)  # the force terms are part of the check


def _impulse_derivatives_are_stale(name: str) -> bool:
    """Whether a second ``ContactModes.impulse_derivatives`` at the same point gives another ``dv+/dq``
    (Pinocchio 4.1 keeps ``data.dvc_dq`` between ``computeImpulseDynamicsDerivatives`` calls;
    ``nvc_pin/dynamics/hybrid/impact.py`` clears it, ``ContactModes`` does not yet)."""
    legged = load_legged(name)
    robot = legged.robot
    modes = ContactModes(robot.model, robot.actuation, legged.foot_ids)
    q, v = legged.x_stand[: robot.nq], np.linspace(-1.0, 1.0, robot.nv)
    first = modes.impulse_derivatives(q, v, (True,) * 4)[1]
    return not np.array_equal(first, modes.impulse_derivatives(q, v, (True,) * 4)[1])


@pytest.mark.parametrize("name", QUADRUPEDS)
def test_the_touchdown_impulse_rows_pass_on_the_quadrupeds(name):
    report = check_derivatives(name, only=["impulse"], states=2)
    assert {r.quantity for r in report.rows} == {
        f"impulse dv+/d{k} ({label})" for k in ("q", "v-") for label in ("4 feet", _diagonal(name))
    }
    if _impulse_derivatives_are_stale(name):
        # the check catches it: dv+/dq is wrong from the second call on, dv+/dv- is right
        assert {r.quantity for r in report.failures()} == {f"impulse dv+/dq ({s})" for s in ("4 feet", _diagonal(name))}
        pytest.xfail("ContactModes.impulse_derivatives does not clear Pinocchio 4.1's stale data.dvc_dq")
    assert report.passed, report.format()


def test_a_wrong_contact_entry_is_caught_and_named(monkeypatch):
    wrong = WrongEntry(
        monkeypatch, ContactModes, "derivatives", take=lambda out: out.da_dq, put=lambda out, A: out._replace(da_dq=A)
    )
    report = check_derivatives("solo12", only=["contact"], states=1)
    i, j = wrong.index  # the largest entry of the first stance solve's, on all four feet
    robot = load_legged("solo12").robot
    row = _row(report, "contact da/dq (4 feet)")
    assert not row.passed and row.ratio > 100
    assert _names_entry(row, f"da/dq[a:{_joint_coordinate(robot, i)}, q:{_joint_coordinate(robot, j)}]"), row.where
    assert all(r.passed for r in report.rows if not r.quantity.startswith("contact da/dq"))
    assert not report.passed and row in report.failures()


def test_a_wrong_gradient_through_a_quadruped_s_touchdown_is_caught_and_named(monkeypatch):
    wrong = WrongEntry(monkeypatch, ControlProblem, "adjoint", take=lambda sol: sol.gradient, put=_wrong_gradient)
    report = check_derivatives("go1", only=["legged-gradient"], states=1)
    k, i = wrong.index
    (row,) = report.rows
    assert row.quantity.startswith("legged-gradient dJ/dU (trot, touchdown")
    assert not row.passed and _names_entry(row, f"dJ/dU[step {k}, u:{load_legged('go1').robot.input_names[i]}]"), row


def test_the_legged_rows_are_the_quadrupeds():
    with pytest.raises(InvalidParameter, match="legged") as err:
        check_derivatives("ur5", legged=True)
    assert "solo12" in str(err.value)
    with pytest.raises(InvalidParameter, match="legged"):
        check_derivatives("solo12", floating_base=False, legged=True)
    report = check_derivatives("ur5", only=["contact"])
    assert report.rows == () and any("legged rows" in s for s in report.skipped)
    assert check_derivatives("solo12", only=["contact"], legged=False).rows == ()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"seed": "0"}, "seed"),
        ({"states": 0}, "states"),
        ({"states": 1000}, "states"),
        ({"horizon": 0}, "horizon"),
        ({"dt": 0.0}, "dt"),
        ({"only": ["abba"]}, "only"),
        ({"hybrid": True}, "hybrid"),
    ],
)
def test_bad_settings_are_typed_errors(kwargs, name):
    with pytest.raises(InvalidParameter, match=name) as err:
        check_derivatives("cartpole", **kwargs)
    assert err.value.name == name


def test_unknown_robot_lists_the_valid_names():
    with pytest.raises(RobotNotFound) as err:
        check_derivatives("r2d2")
    assert {"ur5", "solo12", "talos", "biped", "cartpole", "g1"} <= set(err.value.available)


def test_robot_objects_and_the_biped_take_no_floating_base():
    with pytest.raises(InvalidParameter, match="floating_base"):
        check_derivatives(load_robot("cartpole"), floating_base=True)
    with pytest.raises(InvalidParameter, match="floating_base"):
        check_derivatives("biped", floating_base=True)


def test_a_model_whose_mass_matrix_is_singular_is_refused_with_its_joints():
    """A joint that moves only massless links: the forward dynamics are undefined."""
    text = """<robot name="ghost">
      <link name="base"/>
      <link name="arm"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
      </inertial></link>
      <link name="finger"/>
      <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <joint name="knuckle" type="revolute"><parent link="arm"/><child link="finger"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
    </robot>"""
    with pytest.raises(URDFError, match="knuckle") as err:
        check_derivatives(Robot.from_urdf_string(text))
    assert "shoulder" not in str(err.value)


# ------------------------------------------------------------------ the command line
def test_cli_passes_on_a_robot_and_writes_the_json(tmp_path, capsys):
    out = tmp_path / "check.json"
    assert main(["check-derivatives", "double_pendulum", "--seed", "2", "--states", "2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "result: PASS" in text and "feedback dJ/dV (python)" in text
    data = json.loads(out.read_text())
    assert data["passed"] is True and data["seed"] == 2 and data["states"] == 2
    assert {"command", "date", "machine"} <= set(data["provenance"])
    assert all(row["passed"] and row["ratio"] < 1 for row in data["rows"])
    assert {"quantity", "where", "error", "tolerance", "ratio"} <= set(data["rows"][0])


def test_cli_checks_a_quadruped_s_legged_group(capsys):
    assert main(["check-derivatives", "go1", "--only", "contact", "--states", "1"]) == 0
    text = capsys.readouterr().out
    assert "contact dlambda/dq (4 feet)" in text and "note: contact rows: Baumgarte" in text
    assert text.strip().splitlines()[-1].startswith("result: PASS, 12 quantities")


def test_cli_unknown_robot_is_one_line_and_exit_two(capsys):
    assert main(["check-derivatives", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown robot 'no_such_robot'" in err[0] and "ur5" in err[0]


def test_cli_bad_seed_is_one_line_and_exit_two(capsys):
    assert main(["check-derivatives", "cartpole", "--seed", "-3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seed" in err[0]


def test_cli_exits_one_and_names_the_failing_entry(monkeypatch, capsys):
    from nvc_pin.checks.robots import load_target

    cartpole = load_target("cartpole").robot  # as the command loads it: every joint driven
    wrong = WrongEntry(
        monkeypatch, Dynamics, "derivatives", take=lambda out: out[3], put=lambda out, A: (out[0], out[1], out[2], A)
    )
    assert main(["check-derivatives", "cartpole", "--only", "aba"]) == 1
    i, j = wrong.index
    entry = f"da/du[a:{_joint_coordinate(cartpole, i)}, u:{cartpole.input_names[j]}]"
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("result: FAIL") and "aba da/du" in last and entry in last


# ------------------------------------------------------------------ what the checker works around
def test_continuous_joint_differences_are_exact_where_pinocchio_reads_zero():
    """``pin.difference`` on a continuous joint returns 0 for this 4.1e-11 rad difference (its SO(2)
    log: a rounded trace above 2 means no rotation); the checker's difference reads it."""
    import pinocchio as pin

    from nvc_pin.checks.tangent import TangentDifference

    robot = load_robot("double_pendulum_continuous")
    a = np.array([0.6219704986070075, -0.7830406751009494])
    b = np.array([0.6219704986394883, -0.7830406750751499])
    y0 = np.concatenate([a, a, np.zeros(2)])
    y = np.concatenate([b, a, np.zeros(2)])
    assert pin.difference(robot.model, y0[:4], y[:4])[0] == 0.0  # Pinocchio 4.1 (else this workaround is moot)
    d = TangentDifference(robot)(y0, y)
    assert d[0] == pytest.approx(4.148031918e-11, rel=1e-6) and d[1] == 0.0


def test_a_stiff_model_is_checked_with_a_step_that_resolves_its_fastest_mode():
    """iCub's neck (links with mass but no rotational inertia): the fastest mode is over 1000 rad/s,
    so the step is cut below 0.5 / omega and the report says so; the UR5 keeps 0.01 s."""
    from nvc_pin.checks.robots import load_target
    from nvc_pin.checks.samples import check_step, fastest_mode
    from nvc_pin.checks.steps import random_points

    icub = load_target("icub", False).robot
    points = random_points(icub, "aba", 0, 3)
    dt, note = check_step(icub, 0.01, points)
    assert fastest_mode(icub, points) > 1000 and dt <= 0.5 / fastest_mode(icub, points) and "fastest mode" in note
    assert check_step(load_robot("ur5"), 0.01, random_points(load_robot("ur5"), "aba", 0, 3)) == (0.01, None)


def test_the_analytic_side_s_rounding_is_measured_on_an_ill_conditioned_model(monkeypatch):
    """iCub on a free flyer (cond M ~ 1e10): ABA's analytic derivatives round at 5e-14 of their
    largest entry; their measured noise ``E`` in the tolerance accounts for it (seed 2), and
    without it the check would blame a correct derivative."""
    import nvc_pin.checks.steps as steps

    report = check_derivatives("icub", floating_base=True, only=["aba"], seed=2)
    assert report.passed and report.worst.ratio < 0.5, report.format()
    monkeypatch.setattr(steps, "jacobian_noise", lambda jacobian, sizes, seed=0, points=8: 0.0)
    assert not check_derivatives("icub", floating_base=True, only=["aba"], seed=2).passed
