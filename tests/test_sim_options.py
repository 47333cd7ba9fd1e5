"""What stands between the plant and the controller in ``simulate``: measurement noise on the
tangent space, actuation delay, the default loop kept bit for bit; and the plant factory
(``make_plant``, ``PlantSpec``, the ``LINK=F`` parsers)."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from nvc_pin.control.base import UpdateInfo
from nvc_pin.exceptions import InvalidParameter, LinkNotFound, NonFiniteError, ShapeError
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.manifold import StateManifold
from nvc_pin.model.robot import Robot
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.closed_loop import simulate
from nvc_pin.sim.plants import PLANT_KINDS, ModelPlant, PlantSpec, make_plant, parse_damping, parse_mass_scale
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, cartpole_problem, cartpole_robot, initial_state

TS = 0.01  # control period [s]
PARAMS = CartPoleParams(horizon=0.1, ts=TS, generated=False)
SIGMA = np.array([0.01, 0.02, 0.05, 0.1])  # (x_c [m], theta [rad], xdot_c [m/s], thetadot [rad/s])


class Recorder:
    """An open-loop controller: ``u_i = schedule(i)`` whatever it sees; it keeps what it sees."""

    name = "recorder"

    def __init__(self, problem: ControlProblem, schedule):
        self.problem = problem
        self.schedule = schedule
        self.seen: list[np.ndarray] = []
        self.last_info = UpdateInfo(J=0.0, J_default=0.0)

    @property
    def dt(self) -> float:
        return self.problem.dt

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(x))
        return np.atleast_1d(self.schedule(len(self.seen) - 1)).astype(float)


def _forcing(i: int) -> np.ndarray:
    return np.array([5.0 * np.sin(0.3 * i)])  # [N]


@pytest.fixture(scope="module")
def problem() -> ControlProblem:
    return cartpole_problem(PARAMS)


@pytest.fixture(scope="module")
def x0(problem) -> np.ndarray:
    return problem.robot.state({"slider": 0.1, "hinge": 2.5}, {"slider": 0.3, "hinge": -1.0})


# ------------------------------------------------------------------ measurement noise
def test_noise_changes_what_the_controller_sees_not_the_true_state(problem, x0):
    robot, steps = problem.robot, 400
    plant = ModelPlant(robot, TS)
    clean_ctl, noisy_ctl = Recorder(problem, _forcing), Recorder(problem, _forcing)
    clean = simulate(clean_ctl, x0, steps * TS, plant=plant)
    noisy = simulate(noisy_ctl, x0, steps * TS, plant=plant, noise=SIGMA, noise_seed=5)
    # the same controls reach the same plant: the true states are the same, bit for bit
    assert np.array_equal(noisy.controls, clean.controls)
    assert np.array_equal(noisy.states, clean.states)
    # the clean controller sees the true state, the noisy one x (+) n, and the result records it
    assert clean.measured_states is None
    assert np.array_equal(np.array(clean_ctl.seen), clean.states[:-1])
    assert np.array_equal(np.array(noisy_ctl.seen), noisy.measured_states)
    manifold = StateManifold(robot)  # measured (-) true, per step, on the tangent space
    errors = np.array([manifold.difference(x, y) for x, y in zip(noisy.states[:-1], noisy.measured_states)])
    assert errors.shape == (steps, 4)
    np.testing.assert_allclose(errors.std(axis=0), SIGMA, rtol=0.15)  # 400 draws: ~4 % relative spread
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * SIGMA / np.sqrt(steps))
    # the measured configuration stays on the manifold: (cos, sin) of the hinge on the unit circle
    np.testing.assert_allclose(np.hypot(noisy.measured_states[:, 1], noisy.measured_states[:, 2]), 1.0, atol=1e-12)
    assert noisy.noise.tolist() == SIGMA.tolist() and noisy.noise_seed == 5


def test_with_feedback_the_plant_steps_the_true_state(problem, x0):
    plant = ModelPlant(problem.robot, TS)
    clean = simulate(cartpole_nvc(PARAMS), x0, 0.3, plant=plant)
    noisy = simulate(cartpole_nvc(PARAMS), x0, 0.3, plant=plant, noise=SIGMA)
    assert not np.array_equal(noisy.controls, clean.controls)  # the controller reacts to what it sees
    for i in range(noisy.controls.shape[0]):  # the plant never starts from a measurement
        assert np.array_equal(noisy.states[i + 1], plant.step(noisy.states[i], noisy.controls[i]))
    assert not np.array_equal(noisy.measured_states, noisy.states[:-1])


def test_the_same_seed_draws_the_same_noise(problem, x0):
    def seen(seed, noise=SIGMA):
        return simulate(Recorder(problem, _forcing), x0, 0.2, noise=noise, noise_seed=seed).measured_states

    a = seen(3)
    assert np.array_equal(a, seen(3))
    assert not np.allclose(a, seen(4))
    assert np.array_equal(seen((3, 1)), seen([3, 1])) and not np.allclose(seen((3, 1)), a)
    scalar = simulate(Recorder(problem, _forcing), x0, 0.2, noise=0.01, noise_seed=3)
    assert np.array_equal(scalar.measured_states, seen(3, np.full(4, 0.01)))
    assert scalar.noise.tolist() == [0.01] * 4


def test_zero_sigma_leaves_that_coordinate_exact(problem, x0):
    res = simulate(Recorder(problem, _forcing), x0, 0.2, noise=[0.0, 0.0, 0.0, 0.1])
    np.testing.assert_array_equal(res.measured_states[:, :4], res.states[:-1, :4])  # x_c, cos, sin, xdot_c
    assert np.all(res.measured_states[:, 4] != res.states[:-1, 4])


# ------------------------------------------------------------------ actuation delay
@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shifts_the_applied_controls(problem, x0, delay):
    steps = 20
    plant = ModelPlant(problem.robot, TS)
    res = simulate(Recorder(problem, lambda i: i + 1.0), x0, steps * TS, plant=plant, delay=delay)
    commanded = np.arange(1.0, steps + 1.0)[:, None]
    assert np.array_equal(res.commanded_controls, commanded)
    assert np.array_equal(res.controls[:delay], np.zeros((delay, 1)))  # idle while the line fills
    assert np.array_equal(res.controls[delay:], commanded[:-delay])
    x = x0
    for i in range(steps):  # the true states come from the applied controls
        x = plant.step(x, res.controls[i])
        assert np.array_equal(res.states[i + 1], x)
    assert res.delay == delay and res.summary()["plant"]["delay"] == delay


def test_delay_idles_at_the_control_nearest_zero():
    robot = dataclasses.replace(cartpole_robot(), u_min=np.array([2.0]), u_max=np.array([5.0]))
    problem = ControlProblem(robot, QuadraticCost(robot, Q=np.ones(4), x_goal=robot.state({"hinge": 0.0})), 0.1, TS)
    res = simulate(Recorder(problem, lambda i: 4.0), robot.state({"hinge": 0.0}), 5 * TS, delay=2)
    assert res.controls[:, 0].tolist() == [2.0, 2.0, 4.0, 4.0, 4.0]


# ------------------------------------------------------------------ the default loop
def test_the_defaults_are_the_loop_of_before_bit_for_bit(problem):
    x0 = initial_state(problem.robot, np.pi)
    plain = simulate(cartpole_nvc(PARAMS), x0, 0.3)
    defaults = simulate(cartpole_nvc(PARAMS), x0, 0.3, noise=None, noise_seed=0, delay=0)
    # the reference: the controller's own discretization stepped from what the controller computes
    ctl = cartpole_nvc(PARAMS)
    x, X, U = x0, [x0], []
    for i in range(30):
        u = ctl(i * TS, x)
        x = ctl.problem.discretization.step(x, u)
        X.append(x)
        U.append(u)
    for res in (plain, defaults):
        assert np.array_equal(res.states, np.array(X)) and np.array_equal(res.controls, np.array(U))
        assert res.measured_states is None and res.commanded_controls is None
    record = plain.summary()["plant"]
    assert record["controller_model"] is True and record["scheme"] == "euler" and record["dt"] == TS
    assert (record["noise"], record["noise_seed"], record["delay"]) == (None, 0, 0)


def test_a_plant_records_its_description(problem, x0):
    plant = ModelPlant(problem.robot, TS, substeps=2, scale_mass={"pole": 1.2})
    res = simulate(Recorder(problem, _forcing), x0, 0.05, plant=plant, noise=0.001, delay=1)
    assert res.plant == plant.describe()
    assert res.summary()["plant"] == {**plant.describe(), "noise": [0.001] * 4, "noise_seed": 0, "delay": 1}


@pytest.mark.parametrize(
    "options, error, fragment",
    [
        ({"noise": -0.1}, InvalidParameter, r"noise = \[-0.1, -0.1, -0.1, -0.1\].*>= 0"),
        ({"noise": [0.1, 0.1, 0.1]}, ShapeError, r"noise.*\(3,\); expected \(4,\)"),
        ({"noise": [0.1, np.nan, 0.1, 0.1]}, NonFiniteError, "noise"),
        ({"noise": "loud"}, ShapeError, "noise"),
        ({"delay": 1.5}, InvalidParameter, "delay = 1.5.*integer >= 0"),
        ({"delay": -1}, InvalidParameter, "delay = -1.*integer >= 0"),
        ({"delay": True}, InvalidParameter, "delay = True"),
        ({"noise_seed": -1}, InvalidParameter, "noise_seed = -1.*integer >= 0"),
        ({"noise_seed": "abc"}, InvalidParameter, "noise_seed = 'abc'"),
        ({"plant": "mujoco"}, InvalidParameter, "plant = 'mujoco'.*make_plant"),
    ],
)
def test_bad_options_are_typed_errors(problem, x0, options, error, fragment):
    with pytest.raises(error, match=fragment):
        simulate(Recorder(problem, _forcing), x0, 0.05, **options)


def test_a_plant_of_another_period_is_refused(problem, x0):
    with pytest.raises(InvalidParameter, match=r"plant.ts = 0.02.*ts = 0.01 s"):
        simulate(Recorder(problem, _forcing), x0, 0.05, plant=ModelPlant(problem.robot, 0.02))


# ------------------------------------------------------------------ make_plant, PlantSpec, parsers
def test_make_plant_kinds(problem):
    robot = problem.robot
    assert PLANT_KINDS == ("model", "rk4", "mujoco")
    assert make_plant("model", robot, TS) is None
    rk4 = make_plant("rk4", robot, TS, substeps=4, damping={"hinge": 0.01})
    assert isinstance(rk4, ModelPlant)
    assert (rk4.scheme, rk4.substeps, rk4.dt, rk4.describe()["damping"]) == ("rk4", 4, TS / 4, {"hinge": 0.01})
    pytest.importorskip("mujoco")
    mj = make_plant("mujoco", robot, TS, scale_mass={"pole": 1.2}, timestep=0.002)
    record = mj.describe()
    assert record["urdf"] == project_urdf("cartpole") and record["nstep"] == 5 and record["scale_mass"] == {"pole": 1.2}


def test_make_plant_errors(problem):
    robot = problem.robot
    with pytest.raises(InvalidParameter, match="plant = 'rk5'.*one of model, rk4, mujoco"):
        make_plant("rk5", robot, TS)
    with pytest.raises(InvalidParameter, match="plant = 'model'.*'rk4' or 'mujoco'"):
        make_plant("model", robot, TS, scale_mass={"pole": 1.2})
    with pytest.raises(InvalidParameter, match="plant = 'model'"):
        make_plant("model", robot, TS, damping=0.1)
    with pytest.raises(LinkNotFound, match="'polee'.*valid links"):
        make_plant("rk4", robot, TS, scale_mass={"polee": 1.2})
    with pytest.raises(InvalidParameter, match="substeps = 0"):
        make_plant("rk4", robot, TS, substeps=0)
    with open(project_urdf("cartpole"), encoding="utf-8") as fh:
        from_text = Robot.from_urdf_string(fh.read(), ["slider"])
    with pytest.raises(InvalidParameter, match="urdf_path = None.*built from a string"):
        make_plant("mujoco", from_text, TS)


def test_plant_spec_is_plain_data(problem):
    spec = PlantSpec("rk4", 3, scale_mass={"pole": 1.2}, damping={"hinge": 0.01}, noise=[0.1, 0.2, 0.3, 0.4],
                     noise_seed=2, delay=1)
    assert spec.scale_mass == (("pole", 1.2),) and spec.noise == (0.1, 0.2, 0.3, 0.4)
    assert pickle.loads(pickle.dumps(spec)) == spec and hash(spec) == hash(PlantSpec(**dataclasses.asdict(spec)))
    assert spec.for_trial(7).noise_seed == (2, 7) and spec.for_trial(7).for_trial(1).noise_seed == (2, 7, 1)
    assert spec.sim_options() == {"noise": (0.1, 0.2, 0.3, 0.4), "noise_seed": 2, "delay": 1}
    record = spec.record(problem.robot, TS)
    assert record["kind"] == "rk4" and record["substeps"] == 3 and record["scale_mass"] == {"pole": 1.2}
    assert (record["noise"], record["noise_seed"], record["delay"]) == ([0.1, 0.2, 0.3, 0.4], 2, 1)
    own = PlantSpec("model").record(problem.robot, TS, problem.discretization)
    assert own["kind"] == "model" and own["controller_model"] and own["scheme"] == "euler"
    assert PlantSpec().kind == "rk4" and PlantSpec().substeps == 5 and PlantSpec().build(problem.robot, TS) is not None


def test_plant_spec_errors(problem):
    with pytest.raises(InvalidParameter, match="plant = 'euler'.*model, rk4, mujoco"):
        PlantSpec("euler")
    with pytest.raises(InvalidParameter, match="delay = 0.5"):
        PlantSpec(delay=0.5)
    with pytest.raises(InvalidParameter, match="plant = 'model'"):
        PlantSpec("model", scale_mass={"pole": 2.0})
    with pytest.raises(InvalidParameter, match="noise_seed"):
        PlantSpec(noise_seed=-3)
    with pytest.raises(ShapeError, match="noise"):  # the size is known once the robot is
        PlantSpec(noise=(0.1, 0.2)).record(problem.robot, TS)


def test_parse_mass_scale_and_damping():
    assert parse_mass_scale(["pole=1.2", " cart = 0.5"]) == {"pole": 1.2, "cart": 0.5}
    assert parse_mass_scale(None) == {} and parse_damping(["hinge=0.05"]) == {"hinge": 0.05}
    for bad, fragment in (("pole", "LINK=NUMBER"), ("pole=heavy", "LINK=NUMBER"), ("=1.2", "LINK=NUMBER"),
                          ("pole=nan", "LINK=NUMBER")):
        with pytest.raises(InvalidParameter, match=f"--plant-mass-scale = '{bad}'.*{fragment}"):
            parse_mass_scale([bad])
    with pytest.raises(InvalidParameter, match="given 'pole' twice"):
        parse_mass_scale(["pole=1.2", "pole=1.3"])
    with pytest.raises(InvalidParameter, match="--plant-damping = 'hinge:0.1'.*JOINT=NUMBER"):
        parse_damping(["hinge:0.1"])
