"""The benchmark helpers behind ``nvc-pin bench`` measure what they say (no timing asserted).

The Crocoddyl peer is stood in for by a fake interpreter (``fake_peer``): a script run by this
interpreter that parses its command line with the real peer's ``parse_args`` (a stub module stands
in for ``crocoddyl``), reads the problem file, and reports a slow numpy reference of ``J`` and the
contract's plant, so the whole path (problem file, command line, JSON, agreement check) is tested
without Crocoddyl.
"""

from __future__ import annotations

import json
import stat
import sys

import numpy as np
import pytest

from nvc_pin.exceptions import InvalidParameter, PeerError, PeerNotFound, SolverError
from nvc_pin.experiments.bench import cartpole as bench
from nvc_pin.experiments.bench import iterations, peer, scaling, timing
from nvc_pin.sim.plants import PlantSpec
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state

# the peer's runner and contract are tooling of the repository (benchmarks/peers/), imported as the bench does
crocoddyl_runner = peer.peer_runner()
CROCODDYL_CARTPOLE = crocoddyl_runner.CROCODDYL_CARTPOLE
CartPoleSpec = crocoddyl_runner.CartPoleSpec
contract = sys.modules["cartpole_contract"]
plant_step, reference_controls = contract.plant_step, contract.reference_controls


def test_nvc_iteration_refuses_to_time_a_failing_update():
    """talos_arm's zero-torque rollout diverges at dt = 10 ms: timing it would time nothing."""
    robot = scaling.scaling_robot("talos_arm")
    with pytest.raises(SolverError, match="talos_arm"):
        iterations.nvc_iteration_ms(robot, 200, 0.01, 1)
    t, floor = iterations.nvc_iteration_ms(robot, 50, scaling.MODEL_DT, 1)
    assert t > 0 and floor > 0


def test_scaling_table_has_every_row():
    res = scaling.bench_scaling(repeats=1, horizons=(20, 40), robots=("cartpole", "ur5"), python_path=False)
    assert [r["N"] for r in res["by_horizon"]] == [20, 40]
    assert [r["robot"] for r in res["by_model"]] == ["cartpole", "ur5"]
    assert all(np.isfinite(r["ratio"]) and r["ratio"] > 0 for r in res["by_model"])
    for r in res["by_horizon"] + res["by_model"]:
        assert r["ilqr_error"] is None
        assert np.isfinite(r["ilqr_ms"]) and r["ilqr_ms"] > 0 and r["ilqr_forward_per_it"] >= 1
        assert r["nvc_ilqr_ratio"] == pytest.approx(r["nvc_ms"] / r["ilqr_ms"], rel=1e-12)
    text = scaling.format_scaling(res)
    assert "ur5" in text and "linear fit" in text and "iLQR [ms]" in text and "NVC/iLQR" in text


def test_ilqr_iteration_times_the_shared_problem():
    """Both controllers time one problem; iLQR's update is reset, so every call runs ITERATIONS."""
    robot = scaling.scaling_robot("cartpole")
    setup = iterations.scaling_problem(robot, 30, scaling.MODEL_DT)
    t, fwd = iterations.ilqr_iteration_ms(robot, 30, scaling.MODEL_DT, 3, setup=setup)
    assert np.isfinite(t) and t > 0 and fwd >= 1
    t_nvc, _ = iterations.nvc_iteration_ms(robot, 30, scaling.MODEL_DT, 1, setup=setup)
    assert np.isfinite(t_nvc) and t_nvc > 0


def test_a_refused_ilqr_row_is_shown_not_raised(monkeypatch):
    """A failing iLQR update leaves its reason in the row and the table, the bench goes on."""

    def refuse(robot, N, dt, setup):
        raise SolverError(f"the timed iLQR update on {robot.name!r} did not run 5 accepted iterations")

    monkeypatch.setattr(scaling, "ilqr_update", refuse)
    res = scaling.bench_scaling(repeats=1, horizons=(20, 40), robots=("cartpole",), python_path=False)
    row = res["by_model"][0]
    assert row["ilqr_ms"] is None and row["nvc_ilqr_ratio"] is None and "accepted iterations" in row["ilqr_error"]
    text = scaling.format_scaling(res)
    assert "failed" in text and "iLQR failed on cartpole" in text


def test_ilqr_iteration_refuses_to_time_a_failing_update():
    """talos_arm's zero-torque rollout diverges at dt = 10 ms: iLQR has nothing to improve."""
    robot = scaling.scaling_robot("talos_arm")
    with pytest.raises(SolverError, match="talos_arm"):
        iterations.ilqr_iteration_ms(robot, 200, 0.01, 1)


def test_an_installed_package_without_the_peer_says_so(tmp_path, monkeypatch):
    """An installed wheel has no benchmarks/peers/: the bench with a Crocoddyl interpreter is refused
    with a typed error before anything runs, and the error names where the runner was looked for."""
    monkeypatch.setattr(peer, "PEERS_DIR", tmp_path / "benchmarks" / "peers")
    with pytest.raises(PeerNotFound, match="source repository") as info:
        bench.bench_cartpole(0.1, 1, controllers=("nvc",), croc_python=sys.executable, progress=False)
    assert info.value.path == tmp_path / "benchmarks" / "peers" / "cartpole_runner.py"
    assert isinstance(info.value, PeerError)


def test_crocoddyl_python_must_be_an_interpreter(tmp_path):
    with pytest.raises(InvalidParameter, match="crocoddyl-python"):
        crocoddyl_runner.crocoddyl_python(str(tmp_path / "missing"))


def test_alternating_medians_call_each_function_in_turn():
    calls = []
    meds = timing.alternating_medians_ms([lambda: calls.append("a"), lambda: calls.append("b")], 3)
    assert calls == ["a", "b"] * 3 and len(meds) == 2 and all(m >= 0 for m in meds)


# ------------------------------------------------------------------- cart-pole rows
def test_cartpole_rows_are_the_settings_they_name():
    kind, p = bench.cartpole_setting("nvc")
    assert kind == "nvc" and p == CartPoleParams()
    kind, p = bench.cartpole_setting("nvc-paper@pinocchio")
    assert kind == "nvc" and p == CartPoleParams.paper(generated=False)
    kind, p = bench.cartpole_setting("ilqr")  # iLQR solves the robust NVC's problem
    assert kind == "ilqr" and p == CartPoleParams()
    assert bench.cartpole_setting("crocoddyl") == (None, CartPoleParams())
    assert bench.cartpole_setting("crocoddyl-paper") == (None, CartPoleParams.paper())
    for bad in ("nvc-verbatim", "nvc@cuda", "crocoddyl@pinocchio", "sac"):
        with pytest.raises(InvalidParameter, match="nvc-paper@pinocchio"):
            bench.cartpole_setting(bad)


def test_cartpole_update_runs_on_the_rk4_plant_and_says_whether_it_inverted():
    """3 s from hanging on RK4 x 5: the robust NVC and iLQR both invert (they do in ~1.5-1.8 s)."""
    for name in ("nvc", "ilqr"):
        row = bench.cartpole_update_ms(name, 3.0)
        assert row["plant"]["plant"] == "model" and row["plant"]["scheme"] == "rk4"
        assert row["plant"]["substeps"] == 5 and row["plant"]["dt"] == pytest.approx(0.001)
        assert row["steps"] == 600 and row["median_ms"] > 0 and row["p90_ms"] >= row["median_ms"]
        assert row["inverted"] is True and 0.0 < row["converged_at"] < 2.0, (name, row)
    short = bench.cartpole_update_ms("ilqr", 0.1, plant=PlantSpec(kind="model"))
    assert short["inverted"] is None and short["plant"]["controller_model"]


def test_bench_cartpole_table_without_crocoddyl():
    res = bench.bench_cartpole(duration=0.1, rounds=2, controllers=("nvc", "nvc-paper", "ilqr"), progress=False)
    rows = res["controllers"]
    assert list(rows) == ["nvc", "nvc-paper", "ilqr"]
    assert rows["nvc"]["N"] == 200 and rows["nvc-paper"]["N"] == 440 and rows["ilqr"]["N"] == 200
    assert rows["nvc"]["setting"] == "robust" and rows["nvc-paper"]["setting"] == "table2"
    for row in rows.values():
        assert len(row["round_medians_ms"]) == 2 and row["median_ms"] == pytest.approx(np.median(row["round_medians_ms"]))
        assert row["inverted"] is None  # 0.1 s: no verdict
    rr = res["round_ratios"]["ilqr/nvc"]
    assert res["ratios"]["ilqr/nvc"] == pytest.approx(np.median(rr))
    assert rr == pytest.approx([a / b for a, b in zip(rows["ilqr"]["round_medians_ms"], rows["nvc"]["round_medians_ms"])])
    crit = res["criterion"]["ilqr/nvc"]
    assert crit["required_at_least"] == 2.0 and crit["holds"] == (res["ratios"]["ilqr/nvc"] >= 2.0)
    assert "crocoddyl/nvc" not in res["criterion"]
    assert res["plant"]["scheme"] == "rk4" and res["plant"]["substeps"] == 5
    assert res["problem"]["N"] == 200 and res["problem"]["R_u"] == 0.2 and np.any(res["problem"]["P"])
    text = bench.format_cartpole(res)
    assert "NVC robust" in text and "NVC Table II" in text and "criterion ilqr/nvc >= 2" in text
    assert "RK4, 5 steps of 1 ms" in text


# ------------------------------------------------------------ the peer's contract
def test_contract_plant_is_our_plant():
    """The peer's plant (pin + numpy) is nvc_pin's RK4 x 5 plant and, as Euler x 1, the controllers' model."""
    p = CartPoleParams(generated=False)
    problem = cartpole_problem(p)
    robot = problem.robot
    model, data = robot.model, robot.model.createData()
    ours = PlantSpec().build(robot, p.ts)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = robot.state({"slider": rng.uniform(-1, 1), "hinge": rng.uniform(-4, 4)})
        x[robot.nq:] = rng.uniform(-3, 3, robot.nv)
        u = rng.uniform(-20, 20)
        np.testing.assert_allclose(plant_step(model, data, x, u, p.ts, "rk4", 5), ours.step(x, np.array([u])),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(plant_step(model, data, x, u, p.ts, "euler", 1),
                                   problem.discretization.step(x, np.array([u])), rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="scheme"):
        plant_step(model, data, x, 0.0, p.ts, "midpoint", 1)


def test_problem_file_carries_our_weights_exactly(tmp_path):
    problem = cartpole_problem(CartPoleParams(generated=False))
    spec = crocoddyl_runner.peer_spec(problem, "robust")
    path = str(tmp_path / "p.json")
    spec.write(path)
    back = CartPoleSpec.read(path)
    assert back.N == 200 and back.horizon == 1.0 and back.dt == 0.005 and back.name == "robust"
    for a, b in ((back.Q, problem.cost_model.Q), (back.P, problem.cost_model.P), (back.R_u, [[0.2]]),
                 (back.x_goal, problem.cost_model.x_goal)):
        assert np.array_equal(a, b)  # bit for bit: JSON floats round-trip
    paper = crocoddyl_runner.peer_spec(cartpole_problem(CartPoleParams.paper(generated=False)))
    assert paper.P is None and paper.R_u is None and paper.N == 440
    d = spec.to_dict()
    for key, value, fragment in (("P", [[1.0, 2.0], [2.0, 1.0]], "shape"), ("horizon_s", 1.0025, "whole number"),
                                 ("Q", (np.eye(4) + np.triu(np.ones((4, 4)), 1)).tolist(), "symmetric"),
                                 ("R_u", [[-1.0]], "semidefinite")):
        with pytest.raises(ValueError, match=fragment):
            CartPoleSpec.from_dict({**d, key: value})
    with pytest.raises(ValueError, match="missing P"):
        CartPoleSpec.from_dict({k: v for k, v in d.items() if k != "P"})


def test_peer_plant_of_a_plant_spec():
    assert crocoddyl_runner.peer_plant(PlantSpec()) == ("rk4", 5)
    assert crocoddyl_runner.peer_plant(PlantSpec(substeps=2)) == ("rk4", 2)
    assert crocoddyl_runner.peer_plant(PlantSpec(kind="model")) == ("euler", 1)
    for spec in (PlantSpec(kind="mujoco"), PlantSpec(noise=0.01), PlantSpec(delay=1),
                 PlantSpec(scale_mass=(("pole", 1.2),))):
        with pytest.raises(InvalidParameter, match="Crocoddyl peer"):
            crocoddyl_runner.peer_plant(spec)


def test_bench_refuses_a_plant_the_peer_lacks_before_running(tmp_path):
    fake = _fake_peer(tmp_path)
    with pytest.raises(InvalidParameter, match="Crocoddyl peer"):
        bench.bench_cartpole(0.1, 1, controllers=("nvc",), croc_python=str(fake), progress=False,
                             plant=PlantSpec(noise=0.01))
    assert not (tmp_path / "argv.json").exists()  # nothing ran


def test_agreement_check_catches_another_problem():
    problem = cartpole_problem(CartPoleParams(generated=False))
    plant = PlantSpec().build(problem.robot, problem.dt)
    x = initial_state(problem.robot, np.pi)
    for u in reference_controls(problem.N, 20.0)[:, None]:
        x = plant.step(x, u)
    J = problem.cost(initial_state(problem.robot, np.pi), reference_controls(problem.N, 20.0)[:, None])
    good = {"J_reference": J, "plant_reference_state": x.tolist(), "steps": problem.N}
    out = crocoddyl_runner.check_agreement(problem, plant, good, 20.0)
    assert out["J_rel_err"] == 0.0 and out["plant_max_abs_err"] == 0.0
    with pytest.raises(PeerError, match="does not solve our problem"):
        crocoddyl_runner.check_agreement(problem, plant, {**good, "J_reference": J * (1 + 1e-7)}, 20.0)
    with pytest.raises(PeerError, match="does not solve our problem"):
        crocoddyl_runner.check_agreement(problem, plant, {**good, "plant_reference_state": (x + 1e-6).tolist()}, 20.0)
    with pytest.raises(PeerError, match="does not solve our problem"):  # the model's plant is not the RK4 one
        crocoddyl_runner.check_agreement(problem, None, good, 20.0)


FAKE_PEER = """\
#!{python}
# A stand-in for the Crocoddyl peer (see tests/test_bench.py's docstring).
import json, os, sys, types
import numpy as np
import pinocchio as pin

stub = types.ModuleType("crocoddyl")
stub.ActuationModelAbstract = stub.ResidualModelAbstract = object
sys.modules["crocoddyl"] = stub
sys.path.insert(0, os.path.dirname(sys.argv[1]))
import crocoddyl_cartpole as peer
import cartpole_contract as contract

args = peer.parse_args(sys.argv[2:])
with open(os.path.join({log!r}, "argv.json"), "w") as fh:
    json.dump({{"argv": sys.argv[1:], "omp": os.environ.get("OMP_NUM_THREADS")}}, fh)
spec = contract.CartPoleSpec.read(args.problem)
scale = float(os.environ.get("FAKE_PEER_SCALE_P", "1"))
model = peer.load_model(args.urdf)
data = model.createData()
u_max = args.umax[0]
R = 0.0 if spec.R_u is None else spec.R_u[0, 0]
P = np.zeros((4, 4)) if spec.P is None else scale * spec.P

def error(x):
    return np.concatenate([pin.difference(model, spec.x_goal[:3], x[:3]), x[3:] - spec.x_goal[3:]])

x, J = contract.x_hanging(model), 0.0
for u in contract.reference_controls(spec.N, u_max):  # a slow reference of J on the model
    e = error(x)
    J += spec.dt * (0.5 * e @ spec.Q @ e + 0.5 * R * u * u)
    x = contract.plant_step(model, data, x, u, spec.dt, "euler", 1)
J += 0.5 * error(x) @ P @ error(x)
x_plant = contract.plant_reference(model, u_max, spec.dt, spec.N, args.plant, args.plant_substeps)
t = {{"median_ms": 2.0, "p90_ms": 3.0, "mean_ms": 2.1, "max_ms": 4.0}}
case = {{"total": t, "solve": t, "rest": t, "inverted": True, "t_inverted_s": 0.0, "warm_start": args.warm_starts[0],
         "steps": int(round(args.duration / spec.dt)), "max_warmstart_gap": 0.0}}
key = str(u_max)
out = {{"cases": [case], "versions": {{"crocoddyl": "fake", "pin": pin.__version__}},
       "floor": {{key: {{"calc_calcDiff_median_ms": 1.0, "terminal_calc_calcDiff_median_us": 10.0}}}},
       "agreement": {{key: {{"J_reference": J, "plant_reference_state": x_plant.tolist(), "steps": spec.N}}}},
       "problem": spec.to_dict(), "plant": {{"scheme": args.plant, "substeps": args.plant_substeps}},
       "check_model": {{}}}}
with open(args.json, "w") as fh:
    json.dump(out, fh)
"""


def _fake_peer(tmp_path):
    path = tmp_path / "fake-python"
    path.write_text(FAKE_PEER.format(python=sys.executable, log=str(tmp_path)))
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_bench_hands_the_peer_our_problem_and_plant(tmp_path, monkeypatch):
    """Through a fake interpreter: the peer's own argument parser takes the command, the problem file
    carries our P bit for bit, and the agreement check passes on the numpy reference of J."""
    fake = _fake_peer(tmp_path)
    res = bench.bench_cartpole(duration=2.0, rounds=1, controllers=("ilqr",), croc_python=str(fake), progress=False,
                               crocoddyl_cases=("crocoddyl", "crocoddyl-paper"))
    call = json.loads((tmp_path / "argv.json").read_text())
    argv = call["argv"]
    assert argv[0] == CROCODDYL_CARTPOLE and call["omp"] == "1"
    for flag, value in (("--nthreads", "1"), ("--warm-starts", crocoddyl_runner.WARM_START), ("--plant", "rk4"),
                        ("--plant-substeps", "5"), ("--umax", "20.0"), ("--duration", "2.0")):
        assert argv[argv.index(flag) + 1] == value
    ours = cartpole_problem(CartPoleParams(generated=False)).cost_model
    assert set(res["crocoddyl_agreement"]) == {"crocoddyl", "crocoddyl-paper"}
    for n in ("crocoddyl", "crocoddyl-paper"):
        assert res["crocoddyl_agreement"][n]["J_rel_err"] < 1e-12
        assert res["crocoddyl_agreement"][n]["plant_max_abs_err"] == 0.0
    row = res["controllers"]["crocoddyl"]
    assert row["median_ms"] == 2.0 and row["inverted"] is True and row["N"] == 200
    assert res["controllers"]["crocoddyl-paper"]["N"] == 440
    assert "crocoddyl/nvc" not in res["criterion"]  # no "nvc" row, no ratio
    assert res["crocoddyl_warm_start"] == crocoddyl_runner.WARM_START
    assert np.array_equal(res["problem"]["P"], ours.P)
    text = bench.format_cartpole(res)
    assert "Crocoddyl BoxFDDP 1 it (C++)" in text and "crocoddyl solves our problem on our plant" in text

    monkeypatch.setenv("FAKE_PEER_SCALE_P", "1.000001")  # a peer that got another terminal weight
    with pytest.raises(PeerError, match="does not solve our problem"):
        bench.bench_cartpole(0.1, 1, controllers=("ilqr",), croc_python=str(fake), progress=False)


def test_bench_criterion_against_the_fake_crocoddyl(tmp_path):
    fake = _fake_peer(tmp_path)
    res = bench.bench_cartpole(duration=0.1, rounds=1, controllers=("nvc", "ilqr"), croc_python=str(fake),
                               progress=False)
    c = res["criterion"]["crocoddyl/nvc"]
    assert c["required_at_least"] == 3.0 and c["ratio"] == pytest.approx(2.0 / res["controllers"]["nvc"]["median_ms"])
    assert c["holds"] == (c["ratio"] >= 3.0)
    assert res["controllers"]["crocoddyl"]["inverted"] is None  # 0.1 s: no verdict, as for ours


def test_a_failing_peer_is_a_peer_error(tmp_path):
    bad = tmp_path / "bad-python"
    bad.write_text("#!/bin/sh\necho 'ImportError: no crocoddyl here' >&2\nexit 3\n")
    bad.chmod(bad.stat().st_mode | stat.S_IXUSR)
    with pytest.raises(PeerError, match="no crocoddyl here"):
        bench.bench_cartpole(0.1, 1, controllers=("ilqr",), croc_python=str(bad), progress=False)
