"""The biped's stance as a chain pinned at the stance toe (nvc_pin.systems.biped.pinned) has the
dynamics of the floating model under the stance contact: Pinocchio's ABA on the chain against
``pin.constraintDynamics`` (the reference twin), on random stance states, with the torso's mass
scaled too; and the state maps are each other's inverse."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from nvc_pin.dynamics.hybrid.contact import StanceDynamics
from nvc_pin.exceptions import InvalidParameter
from nvc_pin.systems.biped import model as biped
from nvc_pin.systems.biped.pinned import (
    floating_acceleration,
    from_pinned,
    pinned_forces,
    pinned_stance_model,
    to_pinned,
)


def _stance_states(rng, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random stance states (the toe at a random ground point) and torques."""
    out = []
    for _ in range(count):
        q_p, v_p = rng.normal(0.0, 0.4, 3), rng.normal(0.0, 1.5, 3)
        toe = np.array([rng.uniform(-2.0, 2.0), 0.0])
        out.append((from_pinned(q_p, v_p, toe), rng.uniform(-30.0, 30.0, 2)))
    return out


@pytest.mark.parametrize("torso_scale", [1.0, 0.9, 1.1])
def test_the_pinned_chain_has_the_constrained_dynamics(torso_scale):
    robot = biped.make_robot()
    if torso_scale != 1.0:
        i = robot.model.getJointId("torso")
        robot.model.inertias[i] = pin.Inertia(torso_scale * robot.model.inertias[i].mass, robot.model.inertias[i].lever,
                                              torso_scale * robot.model.inertias[i].inertia)
    stance = StanceDynamics(robot.model, robot.actuation, biped.STANCE_FRAME)
    chain = pinned_stance_model(robot)
    data = chain.createData()
    assert (chain.nq, chain.nv) == (3, 3)
    worst = 0.0
    for x, u in _stance_states(np.random.default_rng(4), 12):
        a = stance.acceleration(x[:5], x[5:], u)
        q_p, v_p = to_pinned(x)
        a_p = pin.aba(chain, data, q_p, v_p, pinned_forces(robot.actuation @ u))
        worst = max(worst, np.abs(floating_acceleration(q_p, v_p, a_p) - a).max() / (1.0 + np.abs(a).max()))
    # the contact solve is proximal (mu = 1e-9, 10 iterations: 1e-13 accuracy target)
    assert worst <= 1e-11, worst


def test_the_state_maps_invert_each_other():
    rng = np.random.default_rng(9)
    for x, _ in _stance_states(rng, 5):
        q_p, v_p = to_pinned(x)
        toe = biped.feet(biped.make_robot(), x)[0][[0, 2]]
        np.testing.assert_allclose(from_pinned(q_p, v_p, toe), x, rtol=0, atol=1e-14)
        assert abs(toe[1]) <= 1e-14  # the stance toe on the ground


def test_the_pinned_chain_needs_the_biped():
    from nvc_pin import Robot

    with pytest.raises(InvalidParameter, match="robot"):
        pinned_stance_model(Robot.from_urdf(biped.project_urdf("cartpole")))
