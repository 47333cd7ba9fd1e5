"""Any fixed-base URDF to a goal posture: NVC's settings chosen from the model, run on an RK4 plant.

Give a URDF file (``my_arm.urdf``), a robot of ``example-robot-data`` (``ur5``, ``panda``,
``talos_arm``, ...) or nvc_pin's own (``cartpole``). The goal is ``--goal-q`` (one position per
joint [rad or m]) or, by default, every joint 0.4 rad from the start posture. The weights, the
control period, the horizon and the terminal value come from the model
(:func:`nvc_pin.systems.reach.reach_problem`), and the script prints each with the reason for it.

What you see (headless): the settings, then the outcome: whether every joint reached the goal
(within 0.01 rad and 0.05 rad/s), when, the final error and the compute per step::

    python demos/reach_any_urdf.py                        # the UR5 of example-robot-data
    python demos/reach_any_urdf.py path/to/robot.urdf --goal-q 0.3,-0.5,0.8 --duration 6
    python demos/reach_any_urdf.py panda --plant mujoco   # needs pip install "nvc_pin[mujoco]"
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from nvc_pin import Robot, simulate
from nvc_pin.model.catalogue import example_robot_urdf
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.reach import configuration, offset_goal, reach_outcome, reach_problem, start_posture


def load(name_or_path: str) -> Robot:
    """A URDF file, else a robot of nvc_pin or example-robot-data by name."""
    if os.path.isfile(name_or_path):
        return Robot.from_urdf(name_or_path)
    from nvc_pin.model.catalogue import bundled_robot_names, project_urdf

    if name_or_path in bundled_robot_names():
        return Robot.from_urdf(project_urdf(name_or_path))
    return Robot.from_example_robot_data(name_or_path)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default=example_robot_urdf("ur5")[0], help="URDF path or robot name")
    ap.add_argument("--goal-q", default=None, help="comma-separated joint positions (default: 0.4 rad from the start)")
    ap.add_argument("--duration", type=float, default=4.0, help="simulated time [s] (default 4)")
    ap.add_argument("--plant", choices=("rk4", "mujoco", "model"), default="rk4", help="the simulated robot")
    args = ap.parse_args(argv)

    robot = load(args.robot)
    q_start = start_posture(robot)
    if args.goal_q is None:
        q_goal = offset_goal(robot, q_start, 0.4)
    else:
        q_goal = configuration(robot, np.array([float(s) for s in args.goal_q.split(",")]), "--goal-q")
    reach = reach_problem(robot, q_goal, q_start)
    print(f"{robot.name}: nq = {robot.nq}, nv = {robot.nv}, inputs {list(robot.input_names)}")
    print(reach.settings.describe())
    plant = make_plant(args.plant, robot, reach.problem.dt)
    result = simulate(reach.controller(), reach.x_start, args.duration, plant=plant)
    outcome = reach_outcome(result, reach.x_goal)
    print(f"reached: {outcome.reached}" + (f" at {outcome.time_to_goal:.2f} s" if outcome.reached else "")
          + f"; final position error {outcome.final_position_error:.2e}; compute per step "
          f"{result.compute_ms()['median']:.2f} ms (period {1e3 * reach.problem.dt:g} ms)")
    return outcome.as_dict()


if __name__ == "__main__":
    main()
