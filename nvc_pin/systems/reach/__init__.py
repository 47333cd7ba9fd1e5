"""Reach a joint posture with any fixed-base arm, NVC's settings chosen from the model.

Data flow: :mod:`.postures` (goals, start, position limits) -> :mod:`.problem`
(:func:`reach_problem`: weights, bandwidth, step, horizon, terminal value from the model;
:class:`ReachSettings`, :class:`Reach`) with :mod:`.cost` (:class:`ReachCost`); ``reach.controller()``:
:class:`~nvc_pin.control.NVC` with the terminal policy (:mod:`nvc_pin.control.terminal_policy`) ->
:func:`~nvc_pin.sim.closed_loop.simulate` ->
:mod:`.outcome` (:func:`reach_outcome`); :mod:`.run` (:func:`run_reach`, :func:`sweep_goals`) does all of it on a plant.

.. code-block:: python

    from nvc_pin import Robot, simulate
    from nvc_pin.sim.plants import make_plant
    from nvc_pin.systems.reach import offset_goal, reach_outcome, reach_problem, start_posture

    robot = Robot.from_example_robot_data("panda")
    reach = reach_problem(robot, offset_goal(robot, start_posture(robot), 0.4))
    print(reach.settings.describe())
    result = simulate(reach.controller(), reach.x_start, 6.0, plant=make_plant("rk4", robot, reach.problem.dt))
    print(reach_outcome(result, reach.x_goal))
    # or in one call: nvc_pin.systems.reach.run_reach(robot, goal, plant="mujoco").outcome
"""

from .cost import ReachCost
from .outcome import POSITION_TOL, VELOCITY_TOL, ReachOutcome, reach_outcome
from .postures import (
    PRISMATIC_SCALE,
    BoundedJoint,
    JointLimitError,
    bounded_joints,
    check_within_limits,
    clip_inside,
    configuration,
    joint_scales,
    limit_violation,
    offset_goal,
    random_goals,
    start_posture,
)
from .problem import Reach, ReachSettings, default_effort_limits, reach_problem
from .run import DURATION, ReachRun, run_reach, sweep_goals

__all__ = [
    "DURATION", "POSITION_TOL", "PRISMATIC_SCALE", "VELOCITY_TOL", "BoundedJoint", "JointLimitError", "Reach",
    "ReachCost", "ReachOutcome", "ReachRun", "ReachSettings", "bounded_joints", "check_within_limits", "clip_inside",
    "configuration", "default_effort_limits", "joint_scales", "limit_violation", "offset_goal", "random_goals",
    "reach_outcome", "reach_problem", "run_reach", "start_posture", "sweep_goals",
]
