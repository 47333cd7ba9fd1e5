"""Live viewing in Meshcat: the run replayed at real speed in a browser tab, as often as you like.

Runs the cart-pole swing-up (the robust NVC on an RK4 plant), then starts a private Meshcat server
bound to 127.0.0.1 and prints its URL. Open the URL; playback starts when the tab connects and
repeats until Ctrl-C, which stops the server. On a remote machine, forward the port first
(``ssh -L PORT:127.0.0.1:PORT host``). The translucent green ghost is the goal posture.

What you see: ``Meshcat viewer: http://127.0.0.1:PORT/static/``; in the browser, the cart-pole
swinging up and balancing, over and over. ``--once --no-wait`` plays once without waiting for a
browser and exits (what the smoke test runs)::

    python demos/live_meshcat.py [--duration 8] [--speed 0.5] [--once] [--no-wait]
"""

from __future__ import annotations

import argparse

import numpy as np

from nvc_pin import simulate, viz
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.cartpole import cartpole_nvc, initial_state


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time [s] (default 8)")
    ap.add_argument("--speed", type=float, default=1.0, help="playback rate (1: real time)")
    ap.add_argument("--once", action="store_true", help="play once, then stop the server and exit")
    ap.add_argument("--no-wait", action="store_true", help="do not wait for a browser before playing")
    args = ap.parse_args(argv)

    controller = cartpole_nvc()
    robot = controller.problem.robot
    result = simulate(controller, initial_state(robot, np.pi), args.duration,
                      plant=make_plant("rk4", robot, controller.dt))
    goal = viz.Markers(goal_q=controller.problem.cost_model.x_goal[: robot.nq])
    frames = viz.play_live(robot, result.times, result.states, loop=not args.once, speed=args.speed, markers=goal,
                           wait_for_browser=not args.no_wait)
    print(f"played {frames} frames; the viewer is stopped")
    return frames


if __name__ == "__main__":
    main()
