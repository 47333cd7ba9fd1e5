"""The biped's experiments: Table II by default, standing starts and the start-up kick, the push
map on the compiled plant, and the MuJoCo plant with soft point feet."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nvc_pin.control import NVCSettings
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.experiments.biped.pushes import _summarize, biped_push_map, plot_push_map, push_trial
from nvc_pin.experiments.biped.starts import StandingStarts, biped_starts, capture_coordinate
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, run_biped, torso_push
from nvc_pin.sim.status import RunStatus
from nvc_pin.systems.biped import model as biped
from nvc_pin.systems.biped.startup import (
    DEFAULT_KICKS,
    StartupKick,
    choose_kick,
    fall_reason,
    predict,
    with_stance_rate,
)
from tests.conftest import leaning_state, require_native

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def robot():
    return biped.make_robot()


# ------------------------------------------------------------------ Table II is the default
def test_table_ii_is_the_default_setting():
    p = BipedParams()
    assert p.horizon == biped.TABLE_II["horizon"] == 1.0
    assert p.ts == biped.TABLE_II["ts"] and p.u_max == biped.TABLE_II["u_max"]
    assert (p.nvc.gamma, p.nvc.R, p.nvc.k, p.nvc.step_memory, p.startup) == (0.1, 0.1, 0.5, False, "none")
    assert p.nvc == NVCSettings.biped()
    loop = BipedLoop(p)
    assert loop.problem.N == 100
    assert np.allclose(np.abs(biped.to_paper(np.diag(loop.problem.cost_model.Q))), biped.TABLE_II["Q"])


def test_cli_run_biped_defaults_to_table_ii(tmp_path):
    from nvc_pin.cli.main import main

    out = tmp_path / "walk.json"
    assert main(["run", "biped", "--duration", "0.05", "--quiet", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["params"]["horizon"] == 1.0 and s["plant"]["plant"] == "hybrid"


@pytest.mark.parametrize("kwargs", [{"plant": "bullet"}, {"startup": "magic"}, {"torso_mass_scale": 0.0},
                                    {"nvc": {"iterations": 0}}])
def test_bad_params_say_what_is_valid(kwargs):
    with pytest.raises(InvalidParameter, match="given|valid|one of|factor|integer|NVCSettings"):
        BipedParams(**kwargs)
    with pytest.raises(InvalidParameter, match="iterations = 0 is invalid; expected an integer >= 1"):
        NVCSettings.biped(iterations=0)


def test_nvc_settings_reach_the_controller():
    assert BipedLoop(BipedParams(nvc=NVCSettings.biped(iterations=2))).controller.settings.iterations == 2
    ctl = BipedLoop(BipedParams()).controller
    assert ctl.settings == NVCSettings.biped() and ctl.settings.iterations == 3  # the paper's loop is 1


def test_fall_criterion():
    x = biped.standing_state()
    assert fall_reason(x) is None
    y = x.copy()
    y[1] = 0.69
    assert "hip height" in fall_reason(y)
    y = x.copy()
    y[4] = np.deg2rad(61)
    assert "theta_t" in fall_reason(y)
    y[4] = np.nan
    assert "non-finite" in fall_reason(y)


def test_torso_plant_mass_changes_the_plant_only():
    loop = BipedLoop(BipedParams(torso_mass_scale=1.1))
    torso = loop.plant.model.getJointId("torso")
    assert loop.plant.model.inertias[torso].mass == pytest.approx(11.0)
    assert loop.problem.discretization.model.inertias[torso].mass == pytest.approx(10.0)


# ------------------------------------------------------------------ standing starts
def test_standing_starts_follow_their_distribution(robot):
    starts = StandingStarts(hip_height=(0.99, 1.0), angle_sigma=0.05, rate_sigma=0.2)
    X = np.array([starts.sample(3, i) for i in range(200)])
    assert np.array_equal(X[7], starts.sample(3, 7)) and not np.array_equal(X[7], starts.sample(4, 7))
    for x in X[:20]:
        stance, _ = biped.feet(robot, x)
        assert np.allclose(stance, 0.0, atol=1e-12)  # the stance toe at the origin
        J = np.array([np.cos(x[2]), -np.sin(x[2])])
        assert np.allclose(x[5:7], J * x[7])  # the hip moves with the stance leg (toe still)
    lean = np.arccos(np.clip(X[:, 1], -1, 1))
    assert lean.max() < np.arccos(0.99) + 4 * 0.05
    assert np.std(X[:, 3] - X[:, 2]) == pytest.approx(0.05, rel=0.2)  # swing leg about legs together
    assert np.std(X[:, 7:10], axis=0) == pytest.approx([0.2] * 3, rel=0.2)
    calm = np.array([StandingStarts(stance_rate_sigma=0.02).sample(3, i) for i in range(200)])
    assert np.std(calm[:, 7]) == pytest.approx(0.02, rel=0.2) and np.std(calm[:, 8]) == pytest.approx(0.2, rel=0.2)
    with pytest.raises(InvalidParameter, match="hip_height"):
        StandingStarts(hip_height=(1.0, 1.1))
    with pytest.raises(InvalidParameter, match="rate_sigma"):
        StandingStarts(rate_sigma=-1.0)


def test_capture_coordinate_sign():
    assert capture_coordinate(leaning_state(0.05)) > 0 > capture_coordinate(leaning_state(0.0, -0.1))
    assert capture_coordinate(leaning_state(0.02, -0.1)) == pytest.approx(0.02 - 0.1 / np.sqrt(9.81))


def test_kicks_validate_and_apply():
    k = StartupKick(10.0, -40.0, 0.05)
    plan = k.apply(np.zeros((100, 2)), 0.01, 30.0)
    assert np.array_equal(plan[:5], np.tile([10.0, -30.0], (5, 1))) and not plan[5:].any()
    assert DEFAULT_KICKS[0] == StartupKick()  # the paper's loop is tried first
    with pytest.raises(InvalidParameter, match="duration"):
        StartupKick(0.0, 0.0, -1.0)
    y = with_stance_rate(leaning_state(0.1), 0.2)
    assert y[7] == pytest.approx(0.2) and np.allclose(y[5:7], [np.cos(0.1) * 0.2, -np.sin(0.1) * 0.2])


def test_a_forward_fall_gets_a_kick_that_walks_in_the_prediction(robot):
    """Leaning 0.1 rad forward, the paper's loop keeps the swing foot below the ground and falls
    over it (no touchdown); a swing-leg kick steps in the prediction, and the choice says so
    (this kick for the paper's one iteration per control step)."""
    loop = BipedLoop(BipedParams(nvc=NVCSettings.biped(iterations=1)))
    x0 = leaning_state(0.1)
    model = biped.make_hybrid_discretization(robot, 0.01)
    plain = predict(loop.make_controller, model, x0, StartupKick(), 0.01, 30.0, seconds=2.0, touchdowns=2)
    assert not plain["walked"] and plain["touchdowns"] == 0
    kicks = (StartupKick(), StartupKick(0.0, -30.0, 0.15))
    choice = choose_kick(loop.make_controller, robot, x0, 0.01, 30.0, kicks, seconds=2.5, touchdowns=2, margin=0.0)
    assert [p["walked"] for p in choice.predictions] == [False, True]
    assert choice.kick == kicks[1] and choice.record()["predicted_walk"]


def test_biped_starts_records_every_start(tmp_path):
    out, png = tmp_path / "s.json", tmp_path / "s.png"
    res = biped_starts(2, seed=5, duration=0.3, params=BipedParams(startup="none"), jobs=1, json_path=str(out),
                       plot_path=str(png), progress=False)
    assert res["trials"] == 2 and 0 <= res["walked"] <= 2 and len(res["runs"]) == 2
    assert [r["index"] for r in res["runs"]] == [0, 1]
    assert res["runs"][0]["start_paper"] == pytest.approx(biped.to_paper(StandingStarts().sample(5, 0)).tolist())
    assert json.loads(out.read_text())["distribution"]["hip_height"] == [0.995, 1.0]
    assert png.stat().st_size > 10_000


# ------------------------------------------------------------------ pushes on the compiled plant
def _walking_snapshot(settle: float = 1.7, iterations: int = NVCSettings.biped().iterations):
    loop = BipedLoop(BipedParams(nvc=NVCSettings.biped(iterations=iterations)))
    run = loop.run(biped.standing_state(), settle)
    assert run.status is RunStatus.COMPLETED and run.events  # walking, a touchdown made
    return loop, loop.snapshot(run.states[-1]), settle


def test_held_push_runs_compiled_and_equals_the_python_path(robot):
    require_native("hybrid_sweeps")
    fast = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    slow = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2, backend="python")
    assert fast.uses_native and not slow.uses_native
    x = biped.from_paper([0.2, 0.1, 0.1, 0.0, 0.0, 0.8, -0.5, 0.2, 0.0, 0.0])
    x[1] = np.cos(x[2])
    xf = xs = x
    for k in range(6):
        for d, xx in ((fast, xf), (slow, xs)):
            d.system.stance.tau_hold = torso_push(xx[:5], 300.0) if k < 2 else None
        xf, xs = fast.step(xf, np.array([1.0, -2.0])), slow.step(xs, np.array([1.0, -2.0]))
        assert np.array_equal(xf, xs)
    free = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    y = x
    for _ in range(6):
        y = free.step(y, np.array([1.0, -2.0]))
    assert np.abs(y - xf).max() > 1e-3  # the push acted


def test_held_push_agrees_with_the_continuous_push():
    # the paper's one iteration per control step: with three, the line search's accept / reject
    # decisions amplify the two pushes' small difference in the plant over the 10 control steps
    # (measured: 4 % of the push's effect on the final state; one iteration meets the 0.2 % below)
    loop, snap, t0 = _walking_snapshot(iterations=1)
    held, cont = {}, {}
    assert push_trial(loop, snap, t0, 0.05, 200.0, recover=0.1, stats=held, held=True)
    assert push_trial(loop, snap, t0, 0.05, 200.0, recover=0.1, stats=cont, held=False)
    none = {}
    assert push_trial(loop, snap, t0, 0.05, 0.0, recover=0.1, stats=none)
    diff = np.abs(np.subtract(held["final_state"], cont["final_state"])).max()
    effect = np.abs(np.subtract(held["final_state"], none["final_state"])).max()
    assert diff < 2e-3 * effect and effect > 0.01
    stance = loop.plant.discretization.system.stance
    assert stance.tau_hold is None and stance.tau_ext is None


def test_push_map_simulates_and_draws_every_cell(tmp_path):
    out, png = tmp_path / "p.json", tmp_path / "p.png"
    res = biped_push_map(BipedParams(), phases=2, df=1500.0, block=1, stop_after=1, f_limit=3000.0, settle=1.5,
                         recover=0.6, jobs=1, json_path=str(out), plot_path=str(png), progress=False)
    forces = sorted({c["force_N"] for c in res["cells"]})
    assert 0.0 in forces and min(forces) <= -1500.0 and max(forces) >= 1500.0
    assert res["simulated_cells"] == len(res["cells"]) == 2 * len(forces)  # every phase at every force
    assert res["compiled"] is (biped.make_hybrid_discretization(biped.make_robot(), 0.01)._hybrid is not None)
    assert all(c["tolerated"] for c in res["cells"] if c["force_N"] == 0.0)
    assert not any(c["tolerated"] for c in res["cells"] if abs(c["force_N"]) >= 3000.0)
    for sign in (-1, 1):  # each sign grew until a column without any tolerated cell
        last = max(abs(f) for f in forces if f * sign > 0)
        assert not any(c["tolerated"] for c in res["cells"] if c["force_N"] == sign * last)
    assert json.loads(out.read_text())["n_phases"] == 2 and png.stat().st_size > 10_000


def test_push_map_ranges_are_contiguous_around_zero(tmp_path):
    tol = {-3: False, -2: True, -1: True, 0: True, 1: True, 2: False, 3: True, 4: False}
    cells = [{"phase_index": 0, "force_N": 10.0 * n, "tolerated": ok, "compiled": True} for n, ok in tol.items()]
    res = _summarize(cells, 1, [0.0], 0.8, BipedParams(), 10.0, 0.02, 4.0, 20.0, 21.0)
    ph = res["phases"][0]
    assert ph["contiguous_range_N"] == [-20.0, 10.0] and ph["isolated_tolerated_N"] == [30.0]
    assert ph["largest_tolerated_N"] == {"positive": 30.0, "negative": -20.0}
    assert res["range_N"] == [-20.0, 10.0]
    assert plot_push_map(res, str(tmp_path / "m.png"))


def test_push_map_refuses_mujoco():
    with pytest.raises(InvalidParameter, match="hybrid"):
        biped_push_map(BipedParams(plant="mujoco"), progress=False)


# ------------------------------------------------------------------ MuJoCo plant
def _mujoco_loop(**kw):
    return BipedLoop(BipedParams(plant="mujoco", **kw))


def test_mujoco_plant_maps_states_through_the_stance_labelling():
    plant = _mujoco_loop().plant
    rng = np.random.default_rng(1)
    x = rng.normal(size=10)
    for leg in (0, 1):
        plant.stance_leg = leg
        qpos, qvel = plant.to_mujoco(x)
        assert np.allclose(plant.from_mujoco(qpos, qvel), x)
        assert qpos[2 + leg] == x[2] and qpos[3 - leg] == x[3]  # controller's leg 1 = physical stance leg
    torso = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    assert plant.model.body_mass[torso] == pytest.approx(10.0)
    heavy = _mujoco_loop(torso_mass_scale=1.1).plant
    assert heavy.model.body_mass[torso] == pytest.approx(11.0)


def test_mujoco_plant_stands_on_its_stance_foot():
    loop = _mujoco_loop()
    x = biped.standing_state()
    loop.plant.reset(x)
    for _ in range(5):
        x = loop.plant.step(x, np.zeros(2))
    f = loop.plant.contact_force
    assert f[2] == pytest.approx(35 * 9.81, rel=0.05) and abs(f[0]) < 5.0  # the whole weight on the stance foot
    assert not loop.plant._colliding(1)  # the swing foot (beside the stance foot) does not collide
    rec = loop.plant.contact_record()
    assert 0 < rec["max_penetration_m"] < 0.01


def test_mujoco_touchdown_relabels_like_the_hybrid_model(robot):
    """The touchdown posture with the swing foot 1 cm up and coming down: MuJoCo's contact makes
    the touchdown a few ms after the hybrid model's event, relabels the legs, and hands back nearly
    the plastic-impact velocity."""
    x = biped.from_paper([np.pi / 8, np.pi / 8 + 0.02, 0.1, 0, 0, 0.8, -0.3, 0.0, 0, 0])
    x[0], x[1] = np.sin(x[2]), np.cos(x[2])
    x[5], x[6] = np.cos(x[2]) * x[7], -np.sin(x[2]) * x[7]
    loop = _mujoco_loop()
    plant = loop.plant
    plant.reset(x)
    hyb = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    xm = xh = x
    t_mj = t_hy = None
    for k in range(30):
        hyb.events = []
        xm, xh = plant.step(xm, np.zeros(2)), hyb.step(xh, np.zeros(2))
        t_mj = t_mj if t_mj is not None or not plant.events else k * 0.01 + plant.events[0][1]
        t_hy = t_hy if t_hy is not None or not hyb.events else k * 0.01 + hyb.events[0][1]
        if t_mj is not None and t_hy is not None:
            break
    assert t_mj is not None and t_hy is not None and abs(t_mj - t_hy) < 0.004
    assert plant.stance_leg == 1
    stance, swing = biped.feet(robot, xm)
    assert stance[0] > swing[0]  # leg 1 is the new stance leg, ahead of the old one
    assert abs(stance[2]) < 0.01
    assert np.abs(xm[5:] - xh[5:]).max() < 0.05


def test_mujoco_start_with_the_swing_foot_ahead_below_ground_does_not_touch_down(robot):
    """A standing start whose swing toe is ahead of the stance toe by more than min_lead but below the
    ground (legs nearly together, the stance leg leaning more): the hybrid model's guard needs a
    crossing from above, so no touchdown; MuJoCo's swing foot must not collide at once either, also
    after a run that left it colliding."""
    q1 = 0.09
    x = np.array([np.sin(q1), np.cos(q1), q1, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    stance, swing = biped.feet(robot, x)
    assert swing[0] - stance[0] > 0.05 and swing[2] < 0  # ahead by more than min_lead, below the ground
    hyb = biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2)
    plant = _mujoco_loop().plant
    plant._collide(1, True)  # as a previous run's swing foot may be left
    plant.reset(x)
    xm, xh = x, x
    for _ in range(3):
        hyb.events = []
        xm, xh = plant.step(xm, np.zeros(2)), hyb.step(xh, np.zeros(2))
        assert plant.events == [] and hyb.events == []
    assert plant.stance_leg == 0


def test_mujoco_touchdown_with_backward_steps_swaps_the_legs_once(robot):
    """With backward steps on, the old stance foot (now behind, on the ground, its soft contact
    letting it creep backward) must not count as a backward step at once: one touchdown, one swap."""
    x = biped.from_paper([np.pi / 8, np.pi / 8 + 0.02, 0.1, 0, 0, 0.8, -0.3, 0.0, 0, 0])
    x[0], x[1] = np.sin(x[2]), np.cos(x[2])
    x[5], x[6] = np.cos(x[2]) * x[7], -np.sin(x[2]) * x[7]
    plant = _mujoco_loop(backward_steps=True).plant
    plant.reset(x)
    events = []
    for _ in range(30):
        x = plant.step(x, np.zeros(2))
        events += plant.events
        if events:
            break
    for _ in range(5):  # the periods after the touchdown
        x = plant.step(x, np.zeros(2))
        events += plant.events
    assert len(events) == 1 and plant.stance_leg == 1


def _backward_touchdown(steps: int, plant) -> float | None:
    """From a backward step 8 mm above the ground (stance toe ahead, swing toe behind, the hip moving
    back and down), the time of the first touchdown event of ``plant`` within ``steps`` periods."""
    q1, q2, v1 = -np.pi / 8, np.pi / 8 + 0.02, -0.8
    x = np.array([np.sin(q1), np.cos(q1), q1, q2, 0.0, np.cos(q1) * v1, -np.sin(q1) * v1, v1, 0.0, 0.0])
    if hasattr(plant, "reset"):
        plant.reset(x)
    for k in range(steps):
        plant.events = []
        x = plant.step(x, np.zeros(2))
        if plant.events:
            return k * 0.01 + plant.events[0][1]
    return None


def test_mujoco_plant_takes_backward_steps_when_asked(robot):
    """A backward step touches down on MuJoCo with backward steps on, near the hybrid model's event
    time (guard with ``backward``), and passes through the ground without them (forward-only guard)."""
    t_hybrid = _backward_touchdown(30, biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2,
                                                                        backward=True))
    assert t_hybrid is not None
    t_mujoco = _backward_touchdown(30, _mujoco_loop(backward_steps=True).plant)
    assert t_mujoco is not None and abs(t_mujoco - t_hybrid) < 0.004
    forward_only = _backward_touchdown(int(t_hybrid / 0.01) + 3, _mujoco_loop().plant)
    assert forward_only is None


def test_mujoco_closed_loop_walks_a_few_steps():
    run, s = run_biped(2.5, params=BipedParams(plant="mujoco"), progress=False)
    assert not s["fell"] and s["steps"] >= 1 and s["distance"] > 0.2
    assert s["plant"]["plant"] == "mujoco-biped" and s["plant"]["touchdowns"] == s["steps"]
    assert s["plant"]["max_penetration_m"] < 0.01


def test_mujoco_plant_rejects_bad_contact_settings():
    from nvc_pin.sim.plants.mujoco_biped import FootContact

    with pytest.raises(InvalidParameter, match="radius"):
        FootContact(radius=-0.01)
    with pytest.raises(InvalidParameter, match="solref"):
        BipedLoop(BipedParams(plant="mujoco", contact=FootContact(solref=(0.0005, 1.0))))
    with pytest.raises(InvalidParameter, match="hybrid"):
        _mujoco_loop().push(10.0)


# ------------------------------------------------------------------ the commands, through main()
#: three short starts (0.5 s, 50 control steps each, the paper's loop without the start-up search)
STARTS = ["biped-starts", "--trials", "3", "--seed", "5", "--duration", "0.5", "--startup", "none", "--quiet"]


@pytest.fixture(scope="module")
def starts_serial(tmp_path_factory):
    from nvc_pin.cli.main import main

    d = tmp_path_factory.mktemp("starts")
    rc = main([*STARTS, "--jobs", "1", "--json", str(d / "s.json"), "--plot", str(d / "s.png")])
    return rc, d


def test_biped_starts_command_records_every_start(starts_serial):
    rc, d = starts_serial
    s = json.loads((d / "s.json").read_text())
    assert rc == 0 and (s["trials"], s["seed"], s["duration_s"]) == (3, 5, 0.5)
    assert 0 <= s["walked"] <= 3 and s["fraction"] == s["walked"] / 3
    assert [r["index"] for r in s["runs"]] == [0, 1, 2]
    for i, r in enumerate(s["runs"]):
        assert r["start_paper"] == pytest.approx(biped.to_paper(StandingStarts().sample(5, i)).tolist(), abs=1e-15)
        assert r["walked"] == (r["status"] == "completed") and r["startup"] is None
        assert r["duration_s"] == (0.5 if r["walked"] else r["duration_s"]) and r["steps"] >= 0
    assert s["failed_xi_rad"] == sorted(r["xi_rad"] for r in s["runs"] if not r["walked"])
    p = s["params"]  # the command's defaults: Table II, three iterations, backward steps on
    assert (p["horizon"], p["startup"], p["backward_steps"]) == (1.0, "none", True)
    assert p["nvc"] == BipedParams().nvc.as_dict() and p["nvc"]["iterations"] == 3
    assert s["distribution"]["hip_height"] == [0.995, 1.0]
    assert (d / "s.png").stat().st_size > 10_000


def test_biped_starts_do_not_depend_on_the_worker_count(starts_serial, tmp_path):
    """The three whole starts on three worker processes: the same records bit for bit (but the wall time)."""
    from nvc_pin.cli.main import main

    _, d = starts_serial
    assert main([*STARTS, "--jobs", "3", "--json", str(tmp_path / "p.json")]) == 0

    def runs(path):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in json.loads(path.read_text())["runs"]]

    assert runs(tmp_path / "p.json") == runs(d / "s.json")


def test_biped_pushes_command_maps_every_cell(tmp_path):
    """Two phases, forces in steps of 1500 N up to 3000 N, one iteration per control step (cheap)."""
    from nvc_pin.cli.main import main

    out, png = tmp_path / "p.json", tmp_path / "p.png"
    assert main(["biped-pushes", "--phases", "2", "--df", "1500", "--f-limit", "3000", "--settle", "1.5", "--recover",
                 "0.6", "--iterations", "1", "--jobs", "1", "--quiet", "--json", str(out), "--plot", str(png)]) == 0
    d = json.loads(out.read_text())
    assert (d["n_phases"], d["df_N"], d["settle_s"], d["recover_s"], d["pulse_s"]) == (2, 1500.0, 1.5, 0.6, 0.02)
    assert d["params"]["nvc"] == NVCSettings.biped(iterations=1).as_dict()
    assert d["params"]["plant"] == "hybrid" and d["cycle_period_s"] > 0
    forces = sorted({c["force_N"] for c in d["cells"]})
    assert 0.0 in forces and d["simulated_cells"] == len(d["cells"]) == 2 * len(forces)
    assert all(c["tolerated"] for c in d["cells"] if c["force_N"] == 0.0)
    assert not any(c["tolerated"] for c in d["cells"] if abs(c["force_N"]) >= 3000.0)
    assert [ph["phase"] for ph in d["phases"]] == [0.0, 0.5]
    for ph in d["phases"]:
        lo, hi = ph["contiguous_range_N"]
        assert lo <= 0.0 <= hi
    lo, hi = d["tolerated_everywhere_N"]
    assert lo <= 0.0 <= hi and png.stat().st_size > 10_000
