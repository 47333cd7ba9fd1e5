"""Shared fixtures: robots of several kinds, fixed seeds."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.robot import Robot
from nvc_pin.robots import project_urdf

ROBOT_NAMES = ["cartpole", "double_pendulum", "ur5", "solo12"]


def load_robot(name: str) -> Robot:
    """Cart-pole from urdf/, the rest from example-robot-data (solo12 has a free-flyer base)."""
    if name == "cartpole":
        return Robot.from_urdf(project_urdf("cartpole"), ["slider"])
    return Robot.from_example_robot_data(name, load_visuals=False)


@pytest.fixture(params=ROBOT_NAMES)
def robot(request) -> Robot:
    return load_robot(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
