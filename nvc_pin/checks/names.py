"""Names of the coordinates a Jacobian entry sits at: joints for the tangent space, inputs for ``u``.

A tangent coordinate is named by its joint: ``q:hinge`` (position) or ``v:hinge`` (velocity) for a
one-dof joint, ``q:root_joint[3]`` for the fourth tangent coordinate of a multi-dof joint (a
free-flyer's ``[0:3]`` are its local linear, ``[3:6]`` its angular coordinates). An input is
``u:<name>`` (:attr:`~nvc_pin.model.robot.Robot.input_names`).
"""

from __future__ import annotations

from ..model.robot import Robot


def velocity_names(robot: Robot) -> list[str]:
    """One name per velocity coordinate (nv): its joint, with ``[k]`` for multi-dof joints."""
    names = [""] * robot.nv
    model = robot.model
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        jname = model.names[jid]
        for k in range(joint.nv):
            names[joint.idx_v + k] = jname if joint.nv == 1 else f"{jname}[{k}]"
    return names


def tangent_names(robot: Robot) -> list[str]:
    """The state's tangent coordinates (2 nv): ``q:<joint>`` then ``v:<joint>``."""
    joints = velocity_names(robot)
    return [f"q:{j}" for j in joints] + [f"v:{j}" for j in joints]


def input_names(robot: Robot) -> list[str]:
    """The inputs (nu): ``u:<name>``."""
    return [f"u:{name}" for name in robot.input_names]


def step_names(N: int, per_step: list[str]) -> list[str]:
    """Names of a sequence over ``N`` steps (``U`` (N, nu) flattened): ``step k, <name>``."""
    return [f"step {k}, {name}" for k in range(N) for name in per_step]


def entry(symbol: str, output: str, column: str) -> str:
    """``symbol[output, column]`` (an empty ``output``, a scalar's, is left out)."""
    inside = ", ".join(part for part in (output, column) if part)
    return f"{symbol}[{inside}]"
