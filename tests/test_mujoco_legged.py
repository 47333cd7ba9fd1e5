"""MujocoLeggedPlant (nvc_pin.sim.plants.mujoco_legged): quadrupeds of example-robot-data on MuJoCo's
contacts, against Pinocchio on the same URDF.

Figures the tolerances come from (mujoco 4.2, pin 4.1):

* state map and feet: the round trip is exact to 1e-16; MuJoCo's foot spheres sit on Pinocchio's foot
  frames to 1e-16 m.
* free fall, 0.2 s at 2 m (no contact possible, zero torques, random joints and velocities): MuJoCo's
  RK4 on 1 ms against Pinocchio's ABA under a fourth-order RK4 on 0.2 ms (itself converged to 4e-15):
  solo12 1.3e-14; go1 1e-9 .. 1e-8 on every step size, not an integration error: MuJoCo gives go1's
  seven massless sensor links its minimum mass (7e-9 kg in all) and inertia; with those bounds at
  1e-15 the two agree to 3e-14.
* standing at the SRDF's ``standing`` posture with contact-consistent gravity torques and a joint PD
  at 1 kHz: after 1 s the feet carry 1.00002 m g (solo12) and 1.0003 m g (go1); the spheres sink
  0.86 mm and 1.07 mm (MuJoCo's default contact softness); the base drops 1.2 mm on both.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.exceptions import FrameNotFound, InvalidParameter, ModelMismatch, NonFiniteError, ShapeError, URDFError
from nvc_pin.model.catalogue import example_robot_data_dir, example_robot_urdf
from nvc_pin.model.robot import Robot

mujoco = pytest.importorskip("mujoco")

from nvc_pin.sim.plants.model import scaled_model  # noqa: E402
from nvc_pin.sim.plants.mujoco_legged import MujocoLeggedPlant  # noqa: E402

TS = 0.02  # control period [s]
FEET = {"solo12": ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"), "go1": ("FL_foot", "FR_foot", "RL_foot", "RR_foot")}
SRDF = {"solo12": "solo_description/srdf/solo.srdf", "go1": "go1_description/srdf/go1.srdf"}
#: joint PD gains (Kp [N m/rad], Kd [N m s/rad]) that hold the posture at 1 kHz
GAINS = {"solo12": (5.0, 0.1), "go1": (60.0, 1.0)}


@pytest.fixture(scope="module", params=["solo12", "go1"])
def quadruped(request) -> Robot:
    return Robot.from_example_robot_data(request.param, load_visuals=False)


def _plant(robot: Robot, **kwargs) -> MujocoLeggedPlant:
    return MujocoLeggedPlant(example_robot_urdf(robot.name)[0], robot, FEET[robot.name], TS, **kwargs)


def _random_state(robot: Robot, rng, height: float) -> np.ndarray:
    q = pin.neutral(robot.model)
    q[:3] = [rng.normal(), rng.normal(), height]
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-0.5, 0.5, robot.nu)
    return np.concatenate([q, rng.normal(size=robot.nv)])


# ------------------------------------------------------------------ state map and feet
def test_state_map_and_feet_match_pinocchio(quadruped, rng):
    robot, model = quadruped, quadruped.model
    plant = _plant(robot)
    data = model.createData()
    feet = [model.getFrameId(f) for f in FEET[robot.name]]
    for _ in range(3):
        x = _random_state(robot, rng, rng.uniform(0.2, 1.0))
        qpos, qvel = plant.to_mujoco(x)
        np.testing.assert_allclose(plant.from_mujoco(qpos, qvel), x, rtol=0, atol=1e-14)
        q, v = x[: robot.nq], x[robot.nq :]
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        plant.reset(x)
        # Pinocchio's base velocity is local, MuJoCo's free-joint translation rate is in the world
        np.testing.assert_allclose(plant.data.qvel[:3], data.oMi[1].rotation @ v[:3], rtol=0, atol=1e-14)
        np.testing.assert_allclose(plant.data.qvel[3:6], v[3:6], rtol=0, atol=1e-15)
        expected = np.array([data.oMf[i].translation for i in feet])
        np.testing.assert_allclose(plant.foot_positions(), expected, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ free fall
def _flow(model, data, y):
    """The free-floating dynamics as a smooth ODE in (p world, quaternion xyzw, joint angles, v), so
    that RK4 on it is fourth order (the quaternion is normalised only where it is read)."""
    nq = model.nq
    q = y[:nq].copy()
    q[3:7] /= np.linalg.norm(q[3:7])
    v = y[nq:]
    qx, qy, qz, qw = y[3:7]
    wx, wy, wz = v[3:6]
    dquat = 0.5 * np.array([qw * wx + qy * wz - qz * wy, qw * wy + qz * wx - qx * wz,
                            qw * wz + qx * wy - qy * wx, -(qx * wx + qy * wy + qz * wz)])
    rot = pin.Quaternion(q[6], q[3], q[4], q[5]).matrix()
    acc = pin.aba(model, data, q, v, np.zeros(model.nv))
    return np.concatenate([rot @ v[:3], dquat, v[6:], acc])


def _rk4_reference(model, x0, duration, h):
    data, y = model.createData(), x0.copy()
    for _ in range(round(duration / h)):
        k1 = _flow(model, data, y)
        k2 = _flow(model, data, y + 0.5 * h * k1)
        k3 = _flow(model, data, y + 0.5 * h * k2)
        k4 = _flow(model, data, y + h * k3)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    y[3:7] /= np.linalg.norm(y[3:7])
    return y


def test_free_fall_agrees_with_pinocchio(quadruped, rng):
    robot, model = quadruped, quadruped.model
    x0 = _random_state(robot, rng, 2.0)
    x0[robot.nq :] *= 0.5
    plant = _plant(robot, integrator="RK4")
    plant.reset(x0)
    x = x0
    for _ in range(10):  # 0.2 s
        x = plant.step(x, np.zeros(robot.nu))
        assert plant.data.ncon == 0
    ref = _rk4_reference(model, x0, 10 * TS, 2e-4)
    error = np.concatenate([pin.difference(model, ref[: robot.nq], x[: robot.nq]), x[robot.nq :] - ref[robot.nq :]])
    # measured 1.3e-14 (solo12); go1 1e-8, MuJoCo's minimum mass on its massless sensor links
    assert np.abs(error).max() < (1e-12 if robot.name == "solo12" else 1e-7)
    assert x[2] < 2.0 - 0.15  # it fell


# ------------------------------------------------------------------ standing
def _standing(robot: Robot, radius: float) -> np.ndarray:
    """The SRDF's ``standing`` configuration, the base lowered so the lowest foot sphere touches z = 0."""
    model = robot.model.copy()
    pin.loadReferenceConfigurations(model, os.path.join(example_robot_data_dir(), SRDF[robot.name]), False)
    q = np.array(model.referenceConfigurations["standing"], dtype=float)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    q[2] += radius - min(data.oMf[model.getFrameId(f)].translation[2] for f in FEET[robot.name])
    return q


def _gravity_torques(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joint torques (nu,) [N m] that hold ``q`` still on point feet: the least-norm (torques, foot
    forces) with ``B tau + J_c^T f = g(q)``."""
    model = robot.model
    data = model.createData()
    g = pin.computeGeneralizedGravity(model, data, q)
    pin.computeJointJacobians(model, data, q)
    jac = np.vstack([pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3]
                     for f in FEET[robot.name]])
    a = np.hstack([robot.actuation, jac.T])
    sol = np.linalg.lstsq(a, g, rcond=None)[0]
    assert np.abs(a @ sol - g).max() < 1e-10
    return sol[: robot.nu]


def test_stands_on_its_feet_under_gravity_torques_and_pd(quadruped):
    robot = quadruped
    nq = robot.nq
    plant = _plant(robot)
    q = _standing(robot, plant.foot_radius)
    tau, (kp, kd) = _gravity_torques(robot, q), GAINS[robot.name]

    def law(i, x):
        return tau + kp * (q[7:] - x[7:nq]) - kd * x[nq + 6 :]

    plant.reset(np.concatenate([q, np.zeros(robot.nv)]))
    assert not plant.base_on_ground()
    weight = pin.computeTotalMass(robot.model) * np.linalg.norm(robot.model.gravity.linear)
    for _ in range(50):  # 1 s
        x = plant.step_with(law)
        assert not plant.base_on_ground()
    forces = plant.foot_forces()
    assert forces[:, 2].sum() == pytest.approx(weight, rel=0.05)  # measured 2e-5 (solo12), 3e-4 (go1)
    assert np.all(forces[:, 2] > 0.1 * weight / 4)  # every foot carries
    assert np.abs(forces[:, :2].sum(axis=0)).max() < 0.05 * weight
    assert abs(x[2] - q[2]) < 0.005  # the base dropped 1.2 mm (spheres sinking, legs giving)
    assert 0.0 < plant.penetration() < 0.003  # measured 0.86 mm, 1.07 mm
    np.testing.assert_allclose(plant.foot_positions()[:, 2], plant.foot_radius, atol=0.003)


def test_a_fall_shows_on_the_base():
    robot = Robot.from_example_robot_data("solo12", load_visuals=False)
    plant = _plant(robot)
    x = robot.neutral_state()
    x[2] = 0.3
    x[3:7] = [1.0, 0.0, 0.0, 0.0]  # upside down: the back lands first
    plant.reset(x)
    landed = False
    for _ in range(25):
        x = plant.step(x, np.zeros(robot.nu))
        landed = landed or plant.base_on_ground()
    assert landed and x[2] < 0.1


def test_observing_does_not_change_the_run():
    robot = Robot.from_example_robot_data("solo12", load_visuals=False)
    x0 = robot.neutral_state()
    x0[2], x0[robot.nq + 2] = 0.34, -0.3
    runs = []
    for observe in (False, True):
        plant = _plant(robot)
        plant.reset(x0)
        x = x0
        for _ in range(10):
            x = plant.step(x, np.zeros(robot.nu))
            if observe:
                plant.foot_forces(), plant.foot_positions(), plant.base_on_ground()
        runs.append(x)
    np.testing.assert_array_equal(runs[0], runs[1])


# ------------------------------------------------------------------ pushes and masses
def test_base_force_pushes_the_centre_of_mass():
    """In the air the force is all that moves the centre of mass sideways: m vcom = F t (RK4 keeps
    the momentum to 6e-10; implicitfast to 1e-5)."""
    robot = Robot.from_example_robot_data("go1", load_visuals=False)
    model, data = robot.model, robot.model.createData()
    mass, g = pin.computeTotalMass(model), model.gravity.linear
    plant = _plant(robot, integrator="RK4")
    x0 = robot.neutral_state()
    x0[2] = 2.0
    for push in (20.0, -20.0):
        plant.set_base_force([push, 0.0, 0.0])
        plant.reset(x0)  # the force stays through a reset
        x = x0
        for _ in range(5):
            x = plant.step(x, np.zeros(robot.nu))
        pin.centerOfMass(model, data, x[: robot.nq], x[robot.nq :])
        np.testing.assert_allclose(data.vcom[0], [push * 5 * TS / mass, 0.0, g[2] * 5 * TS], rtol=0, atol=1e-9)
        assert np.sign(data.oMi[1].rotation[0] @ x[robot.nq : robot.nq + 3]) == np.sign(push)  # the base too
    plant.set_base_force(None)
    plant.reset(x0)
    x = plant.step(x0, np.zeros(robot.nu))
    pin.centerOfMass(model, data, x[: robot.nq], x[robot.nq :])
    assert abs(data.vcom[0][0]) < 1e-12


def _body_mass(plant: MujocoLeggedPlant, name: str) -> float:
    return float(plant.model.body_mass[mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, name)])


def test_base_mass_scales_the_root_body(quadruped):
    robot = quadruped
    hip = next(f.name for f in robot.model.frames if f.type == pin.FrameType.BODY and f.parentJoint == 2)
    plain, heavy = _plant(robot), _plant(robot, base_mass=1.5, scale_mass={hip: 2.0})
    root = plain.root_body
    # the rigid base (every link welded to the free-flyer, fused into one body) weighs Pinocchio's joint-1 mass
    # (up to MuJoCo's 1e-9 kg on each massless link: go1 has seven)
    assert _body_mass(plain, root) == pytest.approx(robot.model.inertias[1].mass, rel=0, abs=1e-8)
    assert _body_mass(heavy, root) == pytest.approx(1.5 * robot.model.inertias[1].mass, rel=0, abs=1e-8)
    hip_group = scaled_model(robot.model, {hip: 2.0}).inertias[2].mass  # with the links welded to it
    assert _body_mass(heavy, hip) == pytest.approx(hip_group, rel=0, abs=1e-8)
    # (the model check passed: it compared MuJoCo's model with the robot scaled the same way)
    record = heavy.describe()
    json.dumps(record)
    assert record["base_mass"] == 1.5 and record["root_body"] == root and root in record["root_links"]
    assert record["feet"] == list(FEET[robot.name]) and record["foot_radius"] == 0.02 and record["friction"] == 0.8
    assert record["scale_mass"] == {hip: 2.0} and record["integrator"] == "implicitfast" and record["timestep"] == 0.001


#: the other quadrupeds of example-robot-data: feet, and whether a link inertia needs balancing for MuJoCo
OTHERS = {
    "a1": (("FL_foot", "FR_foot", "RL_foot", "RR_foot"), False),
    "go2": (("FL_foot", "FR_foot", "RL_foot", "RR_foot"), False),
    "b1": (("FL_foot", "FR_foot", "RL_foot", "RR_foot"), True),
    "laikago": (("FL_foot", "FR_foot", "RL_foot", "RR_foot"), False),
    "anymal": (("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"), True),
    "anymal_c": (("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"), True),
    "hyq": (("lf_foot", "rf_foot", "lh_foot", "rh_foot"), True),
}


@pytest.mark.parametrize("name", sorted(OTHERS))
def test_every_quadruped_loads_as_its_robot(name):
    """Built and passed the model check (rigid groups equal after fusing and balancing); the spheres
    sit on the foot frames; the radius is the URDF's foot sphere (b1 4 cm, anymal 3.1 cm, ...)."""
    robot = Robot.from_example_robot_data(name, load_visuals=False)
    feet, balanced = OTHERS[name]
    plant = MujocoLeggedPlant(example_robot_urdf(name)[0], robot, feet, TS)
    assert bool(plant.balanced_inertia) == balanced
    x = robot.neutral_state()
    x[2] = 1.0
    plant.reset(x)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, x[: robot.nq])
    expected = [data.oMf[robot.model.getFrameId(f)].translation for f in feet]
    np.testing.assert_allclose(plant.foot_positions(), expected, rtol=0, atol=1e-12)
    assert 0.015 <= plant.foot_radius <= 0.04


# ------------------------------------------------------------------ refusals
def test_another_robots_urdf_is_refused():
    solo = Robot.from_example_robot_data("solo12", load_visuals=False)
    go1 = Robot.from_example_robot_data("go1", load_visuals=False)
    with pytest.raises(URDFError, match="base_link"):
        MujocoLeggedPlant(example_robot_urdf("go1")[0], solo, FEET["solo12"], TS)
    # a1 has go1's joint names, not its links: the model check names the first joint that differs
    with pytest.raises(ModelMismatch, match="MuJoCo's model of .*a1.urdf.* is not the robot's") as err:
        MujocoLeggedPlant(example_robot_urdf("a1")[0], go1, FEET["go1"], TS)
    assert err.value.joint in go1.joint_names


@pytest.mark.parametrize(("kwargs", "error", "text"), [
    ({"feet": []}, InvalidParameter, "non-empty sequence"),
    ({"feet": "FL_FOOT"}, InvalidParameter, "non-empty sequence"),
    ({"feet": ["FL_FOOT", "FL_FOOT"]}, InvalidParameter, "distinct"),
    ({"feet": ["FL_TOE"]}, FrameNotFound, "FL_TOE.*valid frames: .*FL_FOOT"),
    ({"foot_radius": 0.0}, InvalidParameter, "foot_radius = 0.0"),
    ({"foot_radius": float("nan")}, InvalidParameter, "foot_radius"),
    ({"friction": -0.5}, InvalidParameter, "friction = -0.5"),
    ({"base_mass": 0.0}, InvalidParameter, "base_mass = 0.0"),
    ({"scale_mass": {"torso": 2.0}}, FrameNotFound, "torso.*valid links"),
    ({"integrator": "verlet"}, InvalidParameter, "integrator"),
    ({"ts": 0.0025}, InvalidParameter, "whole multiple"),
])
def test_bad_arguments_are_refused(kwargs, error, text):
    robot = Robot.from_example_robot_data("solo12", load_visuals=False)
    args = {"urdf_path": example_robot_urdf("solo12")[0], "robot": robot, "feet": FEET["solo12"], "ts": TS}
    args.update(kwargs)
    with pytest.raises(error, match=text):
        MujocoLeggedPlant(**args)


def test_bad_calls_are_refused():
    robot = Robot.from_example_robot_data("solo12", load_visuals=False)
    plant = _plant(robot)
    with pytest.raises(InvalidParameter, match="reset"):
        plant.step_with(lambda i, x: np.zeros(robot.nu))
    with pytest.raises(ShapeError, match=r"\(3,\)"):
        plant.set_base_force([1.0, 2.0])
    with pytest.raises(NonFiniteError):
        plant.set_base_force([np.nan, 0.0, 0.0])
    plant.reset(robot.neutral_state())
    with pytest.raises(ShapeError, match=r"law\(0, x\)"):
        plant.step_with(lambda i, x: np.zeros(3))
    with pytest.raises(NonFiniteError, match=r"law\(0, x\)"):
        plant.step_with(lambda i, x: np.full(robot.nu, np.inf))
    arm = Robot.from_example_robot_data("ur5", load_visuals=False)
    with pytest.raises(InvalidParameter, match="free-flyer"):
        MujocoLeggedPlant(example_robot_urdf("ur5")[0], arm, ["tool0"], TS)
