"""Plants (nvc_pin.sim.plants): MuJoCo against Pinocchio on the same URDF, the state mapping, the
parameter changes (mass scaling checked against an edited URDF, damping against an ODE solver),
the typed errors, and the Euler ``ModelPlant`` that is the controller's own model.

Agreement figures these tolerances come from (cart-pole, 1 s from a swinging state, 10 ms
periods; max over the run of |x_mujoco - x_pinocchio|): MuJoCo RK4 and ModelPlant RK4 on the same
step differ by round-off only, 1e-14 .. 2e-13 for steps 1e-3 .. 1e-4 s, unforced and forced. On
different steps the difference is RK4's error, 16x smaller per halving (3.3e-7 at 10 ms, 2e-8 at
5 ms, 5e-10 at 2 ms). On the free-flyer (solo12, 0.2 s) the two RK4s differ by O(h^2), 4x per
halving (6e-7 at h = 1 ms, 1.6e-7 at 0.5 ms): measured against their own 10 us solutions,
nvc_pin's RK4 converges at second order on the free-flyer (local velocities on SE(3)) and
MuJoCo's at fourth (world-frame translation rate).
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin import ModelPlant, MujocoPlant, Plant, make_discretization
from nvc_pin.exceptions import (
    InvalidParameter,
    JointNotFound,
    LinkNotFound,
    MissingDependency,
    ModelMismatch,
    NvcError,
    URDFError,
)
from nvc_pin.model.catalogue import project_urdf
from nvc_pin.model.robot import Robot

mujoco = pytest.importorskip("mujoco")

TS = 0.01  # control period [s]
CARTPOLE = project_urdf("cartpole")


@pytest.fixture(scope="module")
def cartpole() -> Robot:
    return Robot.from_urdf(CARTPOLE, ["slider"])


@pytest.fixture(scope="module")
def solo() -> Robot:
    return Robot.from_example_robot_data("solo12", load_visuals=False)


def _swinging(robot: Robot) -> np.ndarray:
    return robot.state({"slider": 0.1, "hinge": 2.5}, {"slider": 0.3, "hinge": -1.0})


def _forcing(k: int) -> np.ndarray:
    """A 1.5 Hz, 10 N sinusoid on the slider, sampled every period (zero-order hold)."""
    return np.array([10.0 * np.sin(2 * np.pi * 1.5 * k * TS)])


def _run(plant, x0: np.ndarray, steps: int, control) -> np.ndarray:
    plant.reset(x0)
    X = [np.array(x0)]
    for k in range(steps):
        X.append(plant.step(X[-1], control(k)))
    return np.array(X)


def _edited_urdf(text: str, factors: dict[str, float]) -> str:
    """The URDF with each named link's <mass> and <inertia> multiplied (the reference for scale_mass)."""
    root = ET.fromstring(text)
    for link in root.findall("link"):
        s = factors.get(link.get("name"))
        if s is None:
            continue
        inertial = link.find("inertial")
        mass = inertial.find("mass")
        mass.set("value", repr(s * float(mass.get("value"))))
        inertia = inertial.find("inertia")
        for key, value in inertia.attrib.items():
            inertia.set(key, repr(s * float(value)))
    return ET.tostring(root, encoding="unicode")


def _random_configuration(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration drawn from ``rng`` (Pinocchio's own sampler has its own generator)."""
    return pin.integrate(robot.model, pin.neutral(robot.model), rng.normal(size=robot.nv))


def _tangent_error(robot: Robot, A: np.ndarray, B: np.ndarray) -> float:
    nq = robot.nq
    dq = max(np.abs(pin.difference(robot.model, a[:nq], b[:nq])).max() for a, b in zip(A, B))
    return max(dq, float(np.abs(A[:, nq:] - B[:, nq:]).max()))


# ------------------------------------------------------------------ agreement
@pytest.mark.parametrize("forced", [False, True], ids=["unforced", "forced"])
def test_mujoco_agrees_with_pinocchio_on_the_cartpole(cartpole, forced):
    control = _forcing if forced else (lambda k: np.zeros(1))
    x0 = _swinging(cartpole)
    fine = 1e-4
    X_mj = _run(MujocoPlant(CARTPOLE, cartpole, TS, timestep=fine, integrator="RK4"), x0, 100, control)
    X_pin = _run(ModelPlant(cartpole, TS, "rk4", substeps=round(TS / fine)), x0, 100, control)
    assert np.abs(X_mj - X_pin).max() < 1e-11  # measured 2e-13 (unforced), 4e-14 (forced)
    assert np.ptp(X_mj[:, 0]) > 0.05 and np.ptp(X_mj[:, 4]) > 0.5  # cart and pole moved
    # RK4's order: on steps of 10 ms and 5 ms the error to the fine solution drops ~16x
    e1 = np.abs(_run(ModelPlant(cartpole, TS, "rk4", 1), x0, 100, control) - X_mj).max()
    e2 = np.abs(_run(ModelPlant(cartpole, TS, "rk4", 2), x0, 100, control) - X_mj).max()
    assert 1e-8 < e2 < e1 < 1e-6 and 12 < e1 / e2 < 20


def test_mujoco_agrees_with_pinocchio_on_a_free_flyer(solo, rng):
    q = _random_configuration(solo, rng)
    x0 = np.concatenate([q, rng.normal(size=solo.nv)])

    def control(k):
        return 0.3 * np.sin(np.arange(solo.nu) + 10 * k * TS)

    errors = []
    for h in (1e-3, 5e-4):
        X_mj = _run(MujocoPlant(solo.urdf_path, solo, TS, timestep=h), x0, 10, control)
        X_pin = _run(ModelPlant(solo, TS, "rk4", substeps=round(TS / h)), x0, 10, control)
        errors.append(_tangent_error(solo, X_mj, X_pin))
    assert errors[1] < 1e-7  # measured 2.7e-8 over 0.1 s (1.1e-7 at 1 ms)
    assert 3.0 < errors[0] / errors[1] < 5.0  # second order: nvc_pin's RK4 on the free-flyer


# ------------------------------------------------------------------ state mapping
def test_cartpole_mapping_round_trips_and_matches_kinematics(cartpole, rng):
    plant = MujocoPlant(CARTPOLE, cartpole, TS)
    m, d = plant.model, plant.data
    pole_tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5]))
    for _ in range(5):
        theta = rng.uniform(-np.pi, np.pi)
        x = cartpole.state({"slider": rng.normal(), "hinge": theta}, dict(zip(["slider", "hinge"], rng.normal(size=2))))
        qpos, qvel = plant.to_mujoco(x)
        assert qpos[1] == pytest.approx(theta, abs=1e-14)
        np.testing.assert_allclose(plant.from_mujoco(qpos, qvel), x, rtol=0, atol=1e-15)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        data = cartpole.model.createData()
        pin.framesForwardKinematics(cartpole.model, data, x[: cartpole.nq])
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pole")
        oMf = data.oMf[cartpole.model.getFrameId("pole", pin.BODY)]
        np.testing.assert_allclose(d.xpos[bid], oMf.translation, atol=1e-14)
        np.testing.assert_allclose(d.xipos[bid], (oMf * pole_tip).translation, atol=1e-14)  # the 0.1 kg bob
    # MuJoCo's angle past pi comes back as the same point of the circle
    x = plant.from_mujoco(np.array([0.2, 4.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(x[:3], [0.2, np.cos(4.0), np.sin(4.0)])
    assert plant.to_mujoco(x)[0][1] == pytest.approx(4.0 - 2 * np.pi)


def test_free_flyer_mapping_round_trips_and_matches_kinematics(solo, rng):
    plant = MujocoPlant(solo.urdf_path, solo, TS)
    m, d = plant.model, plant.data
    assert m.nq == solo.nq and m.nv == solo.nv and int(m.jnt_type[0]) == int(mujoco.mjtJoint.mjJNT_FREE)
    for _ in range(3):
        q = _random_configuration(solo, rng)
        x = np.concatenate([q, rng.normal(size=solo.nv)])
        qpos, qvel = plant.to_mujoco(x)
        np.testing.assert_allclose(plant.from_mujoco(qpos, qvel), x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(plant.to_mujoco(plant.from_mujoco(qpos, qvel))[1], qvel, rtol=0, atol=1e-14)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        data = solo.model.createData()
        pin.forwardKinematics(solo.model, data, q, x[solo.nq :])
        pin.updateFramePlacements(solo.model, data)
        for link in ("base_link", "FL_FOOT", "HR_LOWER_LEG"):
            fid = solo.model.getFrameId(link, pin.BODY)
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link)
            np.testing.assert_allclose(d.xpos[bid], data.oMf[fid].translation, atol=1e-13)
            np.testing.assert_allclose(d.xmat[bid].reshape(3, 3), data.oMf[fid].rotation, atol=1e-13)
            for local, frame in ((1, pin.LOCAL), (0, pin.LOCAL_WORLD_ALIGNED)):
                twist = np.zeros(6)  # MuJoCo: (angular, linear) at the body origin
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, bid, twist, local)
                vel = pin.getFrameVelocity(solo.model, data, fid, frame)
                np.testing.assert_allclose(twist[3:], vel.linear, atol=1e-13)
                np.testing.assert_allclose(twist[:3], vel.angular, atol=1e-13)
        # Pinocchio's base velocity is local, MuJoCo's free-joint translation rate is in the world
        R = data.oMi[1].rotation
        np.testing.assert_allclose(qvel[:3], R @ x[solo.nq : solo.nq + 3], atol=1e-14)
        np.testing.assert_allclose(qvel[3:6], x[solo.nq + 3 : solo.nq + 6], atol=1e-15)


def test_biped_loads_free_floating_and_round_trips(rng):
    robot = Robot.from_urdf(project_urdf("biped3link"), load_visuals=False)
    plant = MujocoPlant(project_urdf("biped3link"), robot, TS)
    assert "hip_x_link" in plant.describe()["mass_bounded"]
    m, d = plant.model, plant.data
    names = robot.joint_names
    x = robot.state(dict(zip(names, rng.uniform(-1, 1, 5))), dict(zip(names, rng.normal(size=5))))
    qpos, qvel = plant.to_mujoco(x)
    np.testing.assert_allclose(plant.from_mujoco(qpos, qvel), x, rtol=0, atol=1e-15)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_kinematics(m, d)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, x[: robot.nq])
    for toe in ("toe1", "toe2"):
        np.testing.assert_allclose(d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, toe)],
                                   data.oMf[robot.model.getFrameId(toe, pin.BODY)].translation, atol=1e-14)
    # no ground: it falls, as Pinocchio's model does (the 1e-9 kg on hip_x_link barely shows)
    X_mj = _run(plant, x, 10, lambda k: np.zeros(robot.nu))
    X_pin = _run(ModelPlant(robot, TS, "rk4", substeps=10), x, 10, lambda k: np.zeros(robot.nu))
    assert np.abs(X_mj - X_pin).max() < 1e-8
    vcom = []
    for xk in (X_mj[0], X_mj[-1]):
        pin.centerOfMass(robot.model, data, xk[: robot.nq], xk[robot.nq :])
        vcom.append(data.vcom[0].copy())
    np.testing.assert_allclose(vcom[1] - vcom[0], [0.0, 0.0, -9.81 * 10 * TS], atol=1e-7)  # gravity alone


# ------------------------------------------------------------------ parameter changes
def test_scale_mass_is_an_edited_urdf(cartpole, tmp_path):
    with open(CARTPOLE, encoding="utf-8") as fh:
        text = fh.read()
    heavy = Robot.from_urdf_string(_edited_urdf(text, {"pole": 1.2}), ["slider"])
    x0 = _swinging(cartpole)
    inertias = [i.copy() for i in cartpole.model.inertias]
    X_scaled = _run(ModelPlant(cartpole, TS, "rk4", 10, scale_mass={"pole": 1.2}), x0, 100, _forcing)
    X_edited = _run(ModelPlant(heavy, TS, "rk4", 10), x0, 100, _forcing)
    X_nominal = _run(ModelPlant(cartpole, TS, "rk4", 10), x0, 100, _forcing)
    assert np.abs(X_scaled - X_edited).max() < 1e-12  # measured 3e-15
    assert np.abs(X_scaled - X_nominal).max() > 1e-3
    assert all(a.isApprox(b, 0.0) for a, b in zip(cartpole.model.inertias, inertias))  # the user's model stays
    X_mj = _run(MujocoPlant(CARTPOLE, cartpole, TS, timestep=1e-3, scale_mass={"pole": 1.2}), x0, 100, _forcing)
    assert np.abs(X_mj - X_edited).max() < 1e-11  # measured 3e-14 (same RK4 step)


#: The cart-pole with its bob as a link of its own on a fixed joint (Pinocchio fuses it into the
#: hinge's inertia, MuJoCo keeps it a body).
_BOB = """
  <link name="bob">
    <inertial><origin xyz="0.01 0 0.02"/><mass value="0.05"/>
      <inertia ixx="3e-4" ixy="1e-5" ixz="0" iyy="3e-4" iyz="0" izz="2e-4"/></inertial>
  </link>
  <joint name="bob_fixed" type="fixed">
    <parent link="pole"/><child link="bob"/><origin xyz="0 0 0.6" rpy="0.3 0 0"/>
  </joint>
</robot>"""


def test_scale_mass_of_links_fused_by_a_fixed_joint(tmp_path):
    with open(CARTPOLE, encoding="utf-8") as fh:
        text = fh.read().replace("</robot>", _BOB)
    path = tmp_path / "cartpole_bob.urdf"
    path.write_text(text)
    robot = Robot.from_urdf(path, ["slider"])
    factors = {"bob": 2.0, "pole": 0.5, "cart": 1.3}
    edited = Robot.from_urdf_string(_edited_urdf(text, factors), ["slider"])
    x0 = _swinging(robot)
    X_edited = _run(ModelPlant(edited, TS, "rk4", 5), x0, 50, _forcing)
    for one in factors:  # each link alone, then all together
        alone = Robot.from_urdf_string(_edited_urdf(text, {one: factors[one]}), ["slider"])
        X = _run(ModelPlant(robot, TS, "rk4", 5, scale_mass={one: factors[one]}), x0, 50, _forcing)
        assert np.abs(X - _run(ModelPlant(alone, TS, "rk4", 5), x0, 50, _forcing)).max() < 1e-12, one
    assert np.abs(_run(ModelPlant(robot, TS, "rk4", 5, scale_mass=factors), x0, 50, _forcing) - X_edited).max() < 1e-12
    X_mj = _run(MujocoPlant(path, robot, TS, timestep=2e-3, scale_mass=factors), x0, 50, _forcing)
    assert np.abs(X_mj - X_edited).max() < 1e-11


def test_damping_is_a_viscous_force(cartpole):
    from scipy.integrate import solve_ivp

    d = np.array([0.5, 0.05])  # slider [N s/m], hinge [N m s/rad]
    model, data, B = cartpole.model, cartpole.model.createData(), cartpole.actuation

    def f(t, y, u):  # y = (x, theta, xdot, thetadot)
        q = np.array([y[0], np.cos(y[1]), np.sin(y[1])])
        return np.concatenate([y[2:], pin.aba(model, data, q, y[2:], B @ u - d * y[2:])])

    x0 = _swinging(cartpole)
    y = np.array([x0[0], np.arctan2(x0[2], x0[1]), *x0[3:]])
    X_ref = [x0]
    for k in range(100):
        y = solve_ivp(f, (0.0, TS), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(_forcing(k),)).y[:, -1]
        X_ref.append(np.array([y[0], np.cos(y[1]), np.sin(y[1]), y[2], y[3]]))
    X_ref = np.array(X_ref)
    damping = {"slider": 0.5, "hinge": 0.05}
    X = _run(ModelPlant(cartpole, TS, "rk4", 10, damping=damping), x0, 100, _forcing)
    assert np.abs(X - X_ref).max() < 1e-10  # measured 2.5e-11: RK4's error at 1 ms
    assert np.abs(X - _run(ModelPlant(cartpole, TS, "rk4", 10), x0, 100, _forcing)).max() > 1e-2
    X_mj = _run(MujocoPlant(CARTPOLE, cartpole, TS, timestep=1e-3, damping=damping), x0, 100, _forcing)
    assert np.abs(X_mj - X).max() < 1e-11  # measured 5e-15
    # semi-implicit Euler takes -d v at the start of each step
    euler = ModelPlant(cartpole, TS, "euler", 1, damping=damping)
    q, v, u = x0[:3], x0[3:], _forcing(7)
    vn = v + TS * pin.aba(model, data, q, v, B @ u - d * v)
    np.testing.assert_allclose(euler.step(x0, u), np.concatenate([pin.integrate(model, q, TS * vn), vn]), atol=1e-14)
    # a scalar damps every joint; a free-flyer only when named
    assert ModelPlant(cartpole, TS, damping=0.1).describe()["damping"] == {"slider": 0.1, "hinge": 0.1}


def test_scalar_damping_leaves_a_free_flyer_alone(solo):
    plant = MujocoPlant(solo.urdf_path, solo, TS, damping=0.01)
    assert np.all(plant.model.dof_damping[:6] == 0) and np.all(plant.model.dof_damping[6:] == 0.01)
    assert "root_joint" not in ModelPlant(solo, TS, damping=0.01).describe()["damping"]
    named = MujocoPlant(solo.urdf_path, solo, TS, damping={"root_joint": 0.2})
    assert np.all(named.model.dof_damping[:6] == 0.2)


# ------------------------------------------------------------------ plants and the controller's model
def test_the_default_model_plant_is_not_the_controllers_model(cartpole):
    x0, u = _swinging(cartpole), np.array([3.0])
    own = make_discretization(cartpole, TS, "euler").step(x0, u)
    assert np.abs(ModelPlant(cartpole, TS).step(x0, u) - own).max() > 1e-4  # rk4, 5 substeps


def test_an_euler_model_plant_is_the_controllers_model(cartpole):
    x0, u = _swinging(cartpole), np.array([3.0])
    own = ModelPlant(cartpole, TS, scheme="euler", substeps=1)
    assert np.array_equal(own.step(x0, u), make_discretization(cartpole, TS, "euler").step(x0, u))
    three = ModelPlant(cartpole, TS, scheme="euler", substeps=3)
    x = x0
    for _ in range(3):
        x = make_discretization(cartpole, TS / 3, "euler").step(x, u)
    assert np.array_equal(three.step(x0, u), x)
    assert isinstance(own, Plant)


def test_plants_follow_the_protocol_and_describe_themselves(cartpole):
    plants = [ModelPlant(cartpole, TS, scale_mass={"pole": 1.2}, damping={"hinge": 0.005}),
              MujocoPlant(CARTPOLE, cartpole, TS, scale_mass={"pole": 1.2}, damping={"hinge": 0.005})]
    for plant in plants:
        assert isinstance(plant, Plant)
        record = json.loads(json.dumps(plant.describe()))
        assert record["plant"] == plant.name and record["scale_mass"] == {"pole": 1.2}
        assert record["damping"] == {"hinge": 0.005}
    assert plants[1].describe()["integrator"] == "rk4" and plants[1].describe()["nstep"] == 10


def test_mujoco_plant_state_and_reset(cartpole):
    plant = MujocoPlant(CARTPOLE, cartpole, TS)
    x0, u = _swinging(cartpole), np.array([2.0])
    a = plant.step(x0, u)
    assert np.array_equal(plant.step(x0, u), a)  # a state that is not its last one is written in
    b = plant.step(a, u)
    plant.reset(x0)
    assert np.array_equal(plant.step(plant.step(x0, u), u), b)
    with pytest.raises(InvalidParameter, match="x0"):
        plant.reset(np.array([0.0, 2.0, 0.0, 0.0, 0.0]))  # (cos, sin) off the circle


def test_a_closed_loop_on_the_mujoco_plant(cartpole):
    from nvc_pin.sim.closed_loop import simulate
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc

    nvc = cartpole_nvc(CartPoleParams(horizon=0.1, ts=TS, generated=False))
    plant = MujocoPlant(CARTPOLE, nvc.problem.robot, TS)
    result = simulate(nvc, nvc.problem.robot.state({"hinge": 0.2}), 0.05, plant=plant)
    assert result.status == "completed" and result.states.shape == (6, 5)


# ------------------------------------------------------------------ typed errors
def test_unknown_names_list_the_valid_ones(cartpole):
    with pytest.raises(LinkNotFound, match="'polee'.*valid links: .*pole") as err:
        ModelPlant(cartpole, TS, scale_mass={"polee": 1.1})
    assert "cart" in err.value.links
    with pytest.raises(LinkNotFound, match="'polee'.*pole"):
        MujocoPlant(CARTPOLE, cartpole, TS, scale_mass={"polee": 1.1})
    for make in (ModelPlant, lambda r, ts, **kw: MujocoPlant(CARTPOLE, r, ts, **kw)):
        with pytest.raises(JointNotFound, match="'hing'.*valid joints: slider, hinge"):
            make(cartpole, TS, damping={"hing": 0.1})


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), "heavy"])
def test_bad_factors(cartpole, factor):
    with pytest.raises(InvalidParameter, match=r"scale_mass\['pole'\]"):
        ModelPlant(cartpole, TS, scale_mass={"pole": factor})
    with pytest.raises(InvalidParameter, match=r"scale_mass\['pole'\]"):
        MujocoPlant(CARTPOLE, cartpole, TS, scale_mass={"pole": factor})


def test_bad_settings(cartpole):
    with pytest.raises(InvalidParameter, match=r"damping\['hinge'\] = -0.1.*>= 0"):
        ModelPlant(cartpole, TS, damping={"hinge": -0.1})
    with pytest.raises(InvalidParameter, match="damping = -1"):
        MujocoPlant(CARTPOLE, cartpole, TS, damping=-1)
    with pytest.raises(InvalidParameter, match="scheme"):
        ModelPlant(cartpole, TS, scheme="rk45")
    with pytest.raises(InvalidParameter, match="ts = 0.0105.*whole multiple of timestep = 0.001"):
        MujocoPlant(CARTPOLE, cartpole, 0.0105)
    with pytest.raises(InvalidParameter, match="integrator = 'RK45'.*rk4"):
        MujocoPlant(CARTPOLE, cartpole, TS, integrator="RK45")


def test_a_urdf_mujoco_cannot_load(cartpole, tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text('<robot name="broken"><link name="a"></robot>')
    with pytest.raises(URDFError, match="broken.urdf.*MuJoCo cannot load it: .*XML"):
        MujocoPlant(bad, cartpole, TS)
    with pytest.raises(URDFError, match="no such file"):
        MujocoPlant(tmp_path / "missing.urdf", cartpole, TS)
    with pytest.raises(URDFError, match="biped3link.urdf.*no joint 'slider'"):
        MujocoPlant(project_urdf("biped3link"), cartpole, TS)


#: Edits of the cart-pole's URDF, each another robot: (old text, new text, joint, quantity, MuJoCo's, the robot's).
_OTHER_ROBOTS = {
    "pole twice as heavy": ('<mass value="0.1"/>', '<mass value="0.2"/>', "hinge", "the mass it moves", "0.2", "0.1"),
    "hinge axis flipped": ('<axis xyz="0 1 0"/>', '<axis xyz="0 -1 0"/>', "hinge", "the axis", "[0, -1, 0]",
                           "[0, 1, 0]"),
    "prismatic turned revolute": ('type="prismatic"', 'type="revolute"', "slider", "the joint type", "mjJNT_HINGE",
                                  "JointModelPX"),
    "bob 10 cm further": ('<origin xyz="0 0 0.5"/>\n      <mass', '<origin xyz="0 0 0.6"/>\n      <mass', "hinge",
                          "the centre of mass", "[0, 0, 0.6]", "[0, 0, 0.5]"),
    "hinge 10 cm up": ('<origin xyz="0 0 0"/>\n    <axis', '<origin xyz="0 0 0.1"/>\n    <axis', "hinge", "the anchor",
                       "[0, 0, 0.1]", "[0, 0, 0]"),
}


@pytest.mark.parametrize("edit", sorted(_OTHER_ROBOTS))
def test_a_urdf_of_another_robot_is_refused(cartpole, tmp_path, edit):
    """The robot is the cart-pole's URDF; MuJoCo loads an edited copy: refused, naming the joint,
    what differs and both values (each edit is checked to change the file)."""
    old, new, joint, quantity, mj_value, robot_value = _OTHER_ROBOTS[edit]
    with open(CARTPOLE, encoding="utf-8") as fh:
        text = fh.read()
    assert text.count(old) == 1
    path = tmp_path / "other.urdf"
    path.write_text(text.replace(old, new))
    with pytest.raises(ModelMismatch) as err:
        MujocoPlant(path, cartpole, TS)
    e = err.value
    assert (e.joint, e.source) == (joint, str(path)) and e.quantity.startswith(quantity)
    assert e.simulator_value == mj_value and e.robot_value == robot_value
    valid = "the same kind of joint" if quantity == "the joint type" else "the URDF the robot was built from"
    assert isinstance(e, URDFError) and f"; expected {valid}" in str(e)
    with pytest.raises(ModelMismatch):  # with the plant's own mass change too
        MujocoPlant(path, cartpole, TS, scale_mass={"cart": 1.3})


def test_the_robots_own_urdf_is_accepted(cartpole, solo):
    """Legitimate differences pass: the plant's own mass changes (compared as such), links fused
    by a fixed joint in Pinocchio (kept as bodies in MuJoCo), massless links raised to MuJoCo's
    minimum (the biped's hip_x_link, 1e-9 kg), the free-flyer, and the biped's contact plant."""
    from nvc_pin.sim.plants.mujoco_biped import MujocoBipedPlant
    from nvc_pin.systems.biped import model as biped

    for scale in (None, {"pole": 1.2, "cart": 0.7}):
        assert MujocoPlant(CARTPOLE, cartpole, TS, scale_mass=scale).describe()["scale_mass"] == (scale or {})
    assert MujocoPlant(solo.urdf_path, solo, TS, scale_mass={"base_link": 1.1}).model.nv == solo.nv
    robot = Robot.from_urdf(project_urdf("biped3link"), load_visuals=False)
    assert "hip_x_link" in MujocoPlant(project_urdf("biped3link"), robot, TS).describe()["mass_bounded"]
    MujocoBipedPlant(biped.URDF_PATH, biped.make_robot(), TS, scale_mass={"torso": 1.1})


def test_the_check_compares_the_scaled_robot(cartpole, tmp_path):
    """A URDF whose pole is 1.2 times as heavy is the nominal robot's plant with scale_mass
    pole=1.2 in every other way, yet it is refused: the check scales both sides."""
    with open(CARTPOLE, encoding="utf-8") as fh:
        text = fh.read()
    path = tmp_path / "heavy.urdf"
    path.write_text(_edited_urdf(text, {"pole": 1.2}))
    heavy = Robot.from_urdf(path, ["slider"])
    MujocoPlant(path, heavy, TS, scale_mass={"pole": 1.5})  # its own robot, scaled on both sides
    with pytest.raises(ModelMismatch, match=r"joint 'hinge': the mass it moves \[kg\] is 0.12 in MuJoCo and 0.1 in"):
        MujocoPlant(path, cartpole, TS)


def test_missing_mujoco(cartpole, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingDependency, match=r'pip install "nvc_pin\[mujoco\]"') as err:
        MujocoPlant(CARTPOLE, cartpole, TS)
    assert isinstance(err.value, ImportError) and isinstance(err.value, NvcError)
    assert (err.value.package, err.value.extra) == ("mujoco", "mujoco")


def test_too_old_mujoco(cartpole, monkeypatch):
    """A MuJoCo whose MjSpec cannot load a file or delete an element (3.3.3 and older) is named, with
    the version that is needed, before any model is built."""
    import types
    old = types.SimpleNamespace(__version__="3.2.0", MjSpec=type("MjSpec", (), {"from_file": None}))
    monkeypatch.setitem(sys.modules, "mujoco", old)
    with pytest.raises(MissingDependency, match=r"mujoco 3\.2\.0 is installed, MujocoPlant needs mujoco>=3\.3\.4; "
                                                r"pip install -U \"nvc_pin\[mujoco\]\""):
        MujocoPlant(CARTPOLE, cartpole, TS)


def test_nvc_pin_imports_without_mujoco():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import nvc_pin\n"
            "from nvc_pin import MujocoPlant\n"
            "from nvc_pin.exceptions import MissingDependency\n"
            "try:\n    MujocoPlant('x.urdf', None, 0.01)\n"
            "except MissingDependency as exc:\n    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'pip install "nvc_pin[mujoco]"' in out.stdout
