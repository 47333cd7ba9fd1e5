"""A self-contained HTML recording of a run: open it in any browser, offline, and scrub through it.

Runs the cart-pole swing-up (the robust NVC on an RK4 plant) and writes one HTML file with the
Meshcat scene and its animation inlined (no server, no network). The translucent green ghost
is the goal posture; the camera follows a robot that travels far (here it stays put).

What you see: the path of the file and its size; in the browser, the cart-pole swinging up
from hanging and balancing, with play / pause and a time slider (Meshcat's animation controls)::

    python demos/record_html.py [--duration 6] [--out cartpole.html]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from nvc_pin import simulate, viz
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.cartpole import cartpole_nvc, initial_state


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated time [s] (default 6)")
    ap.add_argument("--out", default="cartpole.html", help="the HTML file to write (default cartpole.html)")
    args = ap.parse_args(argv)

    controller = cartpole_nvc()
    robot = controller.problem.robot
    result = simulate(controller, initial_state(robot, np.pi), args.duration,
                      plant=make_plant("rk4", robot, controller.dt))
    goal = viz.Markers(goal_q=controller.problem.cost_model.x_goal[: robot.nq])
    viz.record_html(robot, result.times, result.states, args.out, markers=goal)
    print(f"wrote {os.path.abspath(args.out)} ({os.path.getsize(args.out) / 1e6:.1f} MB): open it in a browser")
    return args.out


if __name__ == "__main__":
    main()
