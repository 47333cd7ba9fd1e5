"""Torques at a rate finer than the control period: the controller's law between updates
(nvc_pin.control.torque_law), the plants' ``step_with`` (nvc_pin.sim.plants.torque) and
``simulate(torque_rate=...)``.

Outcomes and well-conditioned numbers only: one law from one update, a plant stepped under a constant law
against its own ``step``, closed loops judged by whether they reach their goal.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin import Robot, simulate
from nvc_pin.cli.main import main
from nvc_pin.control.torque_law import FeedbackTorque, HeldTorque
from nvc_pin.exceptions import InvalidParameter, NonFiniteError, ShapeError
from nvc_pin.model.manifold import StateManifold
from nvc_pin.sim.plants import HybridPlant, ModelPlant, PlantSpec, make_plant
from nvc_pin.sim.plants.torque import TorquePlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state, inversion_outcome
from nvc_pin.systems.reach import offset_goal, run_reach, start_posture

TS = 0.005


@pytest.fixture(scope="module")
def updated():
    """A cart-pole NVC after two updates from a tilted state, with its returned control."""
    ctl = cartpole_nvc(CartPoleParams(generated=False))
    x = initial_state(ctl.problem.robot, 0.3)
    ctl(0.0, x)
    x = ctl.problem.discretization.step(x, ctl.plan[0])
    u = ctl(TS, x)
    return ctl, x, u


# ------------------------------------------------------------------------------ the law
def test_the_law_at_the_update_is_the_rollouts_control(updated):
    ctl, x, u = updated
    law = ctl.between_updates(5)
    assert isinstance(law, FeedbackTorque) and law.samples == 5
    np.testing.assert_array_equal(law(0, x), u)  # on the nominal at s = 0: the control returned
    fb = ctl.feedback
    np.testing.assert_array_equal(fb.Xbar[0], x)
    y = ctl.problem.cost_model.manifold.integrate(x, np.array([0.01, 0.02, -0.05, 0.1]))  # off the nominal
    np.testing.assert_allclose(law(0, y), fb.first_control(y, ctl.plan[0]), rtol=0, atol=1e-12)


def test_the_law_interpolates_the_nominal_on_the_manifold(updated):
    ctl, _, _ = updated
    fb, model = ctl.feedback, ctl.problem.robot.model
    law = ctl.between_updates(2)
    a, b = fb.Xbar[0], fb.Xbar[1]
    nq = model.nq
    mid = law.nominal[1]
    np.testing.assert_allclose(mid[:nq], pin.interpolate(model, a[:nq], b[:nq], 0.5), atol=1e-15)
    np.testing.assert_allclose(mid[nq:], 0.5 * (a[nq:] + b[nq:]), atol=1e-15)
    man = StateManifold(ctl.problem.robot)
    np.testing.assert_allclose(man.difference(a, mid), man.difference(mid, b), atol=1e-12)  # halfway
    u_mid = np.clip(ctl.plan[0], ctl.u_min, ctl.u_max)
    np.testing.assert_allclose(law(1, mid), u_mid, atol=1e-12)  # on the interpolated nominal: the plan


def test_several_model_steps_per_period_and_a_delay_read_the_right_steps():
    robot = Robot.from_urdf_string(_pendulum_urdf())
    man = StateManifold(robot)
    N, n = 6, robot.ndx
    angles = 0.1 * np.arange(N + 1)
    Xbar = np.array([robot.state({"hinge": a}) for a in angles])
    Xbar[:, robot.nq:] = angles[:, None]
    V = np.arange(N, dtype=float)[:, None]
    K = np.zeros((N, 1, n))
    law = FeedbackTorque(robot.model, man, V, K, Xbar, 4, np.array([-50.0]), np.array([50.0]),
                         steps_per_period=2, first_period=1)
    assert law.steps.tolist() == [2, 2, 3, 3]
    np.testing.assert_allclose(man.difference(Xbar[0], law.nominal[1])[0], 0.25, atol=1e-12)  # 0.2 + 0.05
    np.testing.assert_allclose(law.nominal[:, robot.nq], [0.2, 0.25, 0.3, 0.35], atol=1e-12)
    assert [float(law(i, law.nominal[i])[0]) for i in range(4)] == [2.0, 2.0, 3.0, 3.0]
    with pytest.raises(InvalidParameter, match="horizon"):
        FeedbackTorque(robot.model, man, V, K, Xbar, 4, -1.0, 1.0, steps_per_period=2, first_period=3)
    with pytest.raises(InvalidParameter, match="sample"):
        law(4, Xbar[0])
    assert np.array_equal(law(0, np.full(robot.nx, np.nan)), [0.0])  # a blown-up plant gets no torque
    wild = FeedbackTorque(robot.model, man, V, np.tile([[[1e308, -1e308]]], (N, 1, 1)), Xbar, 1, -1.0, 1.0)
    far = robot.state({"hinge": 3.0})
    far[robot.nq:] = 1e300  # K (x (-) xbar) = 3e308 - 1e608: inf - inf
    assert np.array_equal(wild(0, far), [0.0])  # nor one whose feedback overflows (inf - inf)


def test_controllers_without_gains_hold_their_control():
    ctl = cartpole_nvc(CartPoleParams(generated=False), rollout="open")
    with pytest.raises(InvalidParameter, match="first update"):
        ctl.between_updates(5)
    u = ctl(0.0, initial_state(ctl.problem.robot, 0.2))
    law = ctl.between_updates(5, delay=2)
    assert isinstance(law, HeldTorque) and np.array_equal(law(3, None), u)


# ------------------------------------------------------------------------------ plants
def _cartpole_robot():
    return cartpole_nvc(CartPoleParams(generated=False)).problem.robot


@pytest.mark.parametrize("scheme", ["rk4", "euler"])
def test_model_plant_under_a_constant_law_is_its_step(scheme):
    robot = _cartpole_robot()
    plant = ModelPlant(robot, TS, scheme, substeps=10, scale_mass={"pole": 1.3}, damping=0.02)
    assert isinstance(plant, TorquePlant) and plant.torque_samples(1000.0) == 5
    x, u = initial_state(robot, 2.5), np.array([3.0])
    for samples in (None, 1, 5):
        np.testing.assert_array_equal(plant.step_with(HeldTorque(u), x, samples), plant.step(x, u))
    plant.reset(x)
    np.testing.assert_array_equal(plant.step_with(HeldTorque(u)), plant.step(x, u))  # from the held state
    # a law that changes at each sample is each sample's own hold, chained
    law = lambda i, xi: np.array([float(i)])  # noqa: E731
    y = x
    for i in range(5):
        y = ModelPlant(robot, TS / 5, scheme, substeps=2, scale_mass={"pole": 1.3}, damping=0.02).step(y, [float(i)])
    np.testing.assert_allclose(plant.step_with(law, x, 5), y, rtol=0, atol=1e-14)


def test_mujoco_plant_under_a_constant_law_is_its_step():
    pytest.importorskip("mujoco")
    robot = _cartpole_robot()
    plant = make_plant("mujoco", robot, TS, scale_mass={"pole": 1.2})
    x, u = initial_state(robot, 2.5), np.array([3.0])
    plant.reset(x)
    ref = plant.step(x, u)
    for samples in (None, 1, 5):
        plant.reset(x)
        np.testing.assert_allclose(plant.step_with(HeldTorque(u), x, samples), ref, rtol=0, atol=1e-13)
    assert plant.torque_samples(1000.0) == 5 and plant.torque_samples(200.0) == 1
    with pytest.raises(InvalidParameter, match=r"1 ms.*200, 1000 Hz"):
        plant.torque_samples(2000.0)


def test_hybrid_plant_under_a_constant_law_is_its_step_to_rounding():
    from nvc_pin.systems.biped import model as biped

    robot = biped.make_robot()
    a = HybridPlant(biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2))
    b = HybridPlant(biped.make_hybrid_discretization(robot, 0.01, scheme="rk4", substeps=2))
    x = biped.from_paper([0.2, -0.15, 0.0, 0.0, np.cos(0.2), 1.0, -1.0, 0.0, 0.0, 0.0])  # falls onto its swing foot
    xa = xb = x
    events = 0
    for _ in range(30):
        xa, xb = a.step(xa, np.array([1.0, -1.0])), b.step_with(HeldTorque([1.0, -1.0]), xb, 2)
        assert a.touchdowns() == pytest.approx(b.touchdowns(), abs=1e-9)
        events += len(a.touchdowns())
        np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-8)
    assert events >= 1  # an impact inside a period, located the same
    assert b.torque_samples(200.0) == 2
    with pytest.raises(InvalidParameter, match="5 ms"):
        b.torque_samples(1000.0)


def test_bad_laws_and_rates_are_refused():
    robot = _cartpole_robot()
    plant = ModelPlant(robot, TS, substeps=5)
    x = initial_state(robot, 0.1)
    with pytest.raises(InvalidParameter, match="reset"):
        plant.step_with(HeldTorque([0.0]))
    with pytest.raises(ShapeError, match=r"law\(0, x\)"):
        plant.step_with(lambda i, xi: np.zeros(2), x)
    with pytest.raises(NonFiniteError, match=r"law\(0, x\)"):
        plant.step_with(lambda i, xi: np.array([np.nan]), x)
    with pytest.raises(InvalidParameter, match=r"divisor.*\[1, 5\]"):
        plant.step_with(HeldTorque([0.0]), x, 3)
    for rate in (-1000.0, 0.0, float("nan"), float("inf"), "fast"):
        with pytest.raises(InvalidParameter, match="torque_rate"):
            plant.torque_samples(rate)
    with pytest.raises(InvalidParameter, match=r"1 ms \(5 per control period of 5 ms\): one of 200, 1000 Hz"):
        plant.torque_samples(300.0)
    with pytest.raises(InvalidParameter, match="1 ms"):
        plant.torque_samples(400.0)  # 2 samples per period: not a whole number of the 5 substeps each


def test_simulate_refuses_a_torque_rate_it_cannot_apply():
    ctl = cartpole_nvc(CartPoleParams(generated=False))
    robot = ctl.problem.robot
    x0 = initial_state(robot, 0.1)
    with pytest.raises(InvalidParameter, match="plant=None"):
        simulate(ctl, x0, 0.05, torque_rate=1000.0)
    with pytest.raises(InvalidParameter, match="200, 1000 Hz"):
        simulate(ctl, x0, 0.05, plant=ModelPlant(robot, TS, substeps=5), torque_rate=300.0)
    with pytest.raises(InvalidParameter, match="torque_rate"):
        simulate(ctl, x0, 0.05, plant=ModelPlant(robot, TS, substeps=5), torque_rate=float("nan"))
    with pytest.raises(InvalidParameter, match="step_with"):
        simulate(ctl, x0, 0.05, plant=_StepOnly(ModelPlant(robot, TS)), torque_rate=1000.0)
    with pytest.raises(InvalidParameter, match="horizon"):  # the delayed law reads beyond the plan
        simulate(ctl, x0, 0.05, plant=ModelPlant(robot, TS, substeps=5), torque_rate=1000.0, delay=ctl.problem.N)


class _StepOnly:
    def __init__(self, plant):
        self.step = plant.step


def test_the_spec_picks_substeps_that_give_the_rate():
    robot = _cartpole_robot()
    assert PlantSpec(substeps=None, torque_rate=1000.0).build(robot, 0.01).substeps == 10
    assert PlantSpec(substeps=None, torque_rate=1000.0).build(robot, 0.005).substeps == 5
    assert PlantSpec(substeps=None, torque_rate=1000.0).build(robot, 0.02).substeps == 20
    assert PlantSpec(substeps=None, torque_rate=500.0).build(robot, 0.002).substeps == 5  # 1 sample, >= 5 steps
    assert PlantSpec(substeps=None).substeps == 5 and PlantSpec().sim_options() == \
        {"noise": None, "noise_seed": 0, "delay": 0}
    assert PlantSpec(torque_rate=1000.0).sim_options()["torque_rate"] == 1000.0
    with pytest.raises(InvalidParameter, match="rk4 plant with 3 substeps"):
        PlantSpec(substeps=3, torque_rate=1000.0).build(robot, 0.005)
    with pytest.raises(InvalidParameter, match="model"):
        PlantSpec(kind="model", torque_rate=1000.0)
    with pytest.raises(InvalidParameter, match="torque_rate"):
        PlantSpec(torque_rate=-5.0)


# ------------------------------------------------------------------------------ closed loops
def test_the_cartpole_inverts_with_torques_at_1khz_on_a_changed_plant():
    p = CartPoleParams(generated=False)
    spec = PlantSpec(substeps=None, scale_mass={"pole": 1.2}, torque_rate=1000.0)
    ctl = cartpole_nvc(p)
    robot = ctl.problem.robot
    res = simulate(ctl, initial_state(robot, p.theta0), 3.0, plant=spec.build(robot, ctl.dt), **spec.sim_options())
    out = inversion_outcome(res)
    assert out["success"] and out["converged_at"] < 2.5, out
    assert res.plant["torque_rate"] == 1000.0 and res.plant["torque_samples"] == 5
    assert res.controls.shape == (600, 1) and np.abs(res.controls).max() <= p.u_max


def test_noise_and_delay_run_with_a_torque_rate():
    p = CartPoleParams(generated=False)
    ctl = cartpole_nvc(p)
    robot = ctl.problem.robot
    x0 = initial_state(robot, 0.2)
    kw = {"plant": ModelPlant(robot, TS, substeps=5), "noise": [0.0, 1e-4, 0.0, 1e-3], "noise_seed": 3, "delay": 1}
    held = simulate(ctl, x0, 0.5, **kw)
    ctl.reset()
    rate = simulate(ctl, x0, 2.0, torque_rate=1000.0, **kw)
    assert rate.status_text == "completed" and np.isfinite(rate.states).all()
    np.testing.assert_array_equal(rate.measured_states[0], held.measured_states[0])  # the updates' noise stream
    np.testing.assert_array_equal(rate.controls[0], held.controls[0])  # the idle control while the delay fills
    np.testing.assert_array_equal(rate.commanded_controls[0], held.commanded_controls[0])
    # the outcome, not the path (another BLAS kernel takes another one): held up near the centre after 2 s
    assert np.abs(rate.states[-1, 0]) < 0.2 and abs(np.arctan2(rate.states[-1, 2], rate.states[-1, 1])) < 0.1


def test_an_arm_reaches_its_goal_with_torques_at_1khz():
    robot = Robot.from_example_robot_data("ur5", load_visuals=False)
    q0 = start_posture(robot)
    kind = "mujoco" if _has_mujoco() else "rk4"
    spec = PlantSpec(kind=kind, substeps=None, torque_rate=1000.0)
    run = run_reach(robot, offset_goal(robot, q0, 0.4), q0, duration=2.5, plant=spec, generated=False)
    o = run.outcome
    assert o.reached and o.time_to_goal < 2.0 and o.final_position_error < 1e-3, o
    assert run.summary()["plant"]["torque_rate"] == 1000.0


def test_the_cli_takes_a_torque_rate(tmp_path):
    out = tmp_path / "run.json"
    main(["run", "cartpole", "--duration", "0.2", "--quiet", "--json", str(out), "--torque-rate", "1000",
          "--no-generated"])
    plant = json.loads(out.read_text())["plant"]
    assert plant["torque_rate"] == 1000.0 and plant["torque_samples"] == 5 and plant["substeps"] == 5


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _pendulum_urdf() -> str:
    return ('<robot name="pendulum"><link name="base"/><link name="rod"><inertial><origin xyz="0 0 0.5"/>'
            '<mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<joint name="hinge" type="continuous"><parent link="base"/><child link="rod"/><axis xyz="0 1 0"/>'
            '<limit effort="50" velocity="10"/></joint></robot>')


def test_a_non_finite_torque_ends_the_run_as_diverged():
    ctl = cartpole_nvc(CartPoleParams(generated=False))
    robot = ctl.problem.robot
    ctl.between_updates = lambda samples, delay: HeldTorque([np.nan])  # a plan gone non-finite
    res = simulate(ctl, initial_state(robot, 0.1), 0.05, plant=ModelPlant(robot, TS), torque_rate=1000.0)
    assert res.status_text.startswith("diverged: non-finite state") and len(res.controls) == 1
