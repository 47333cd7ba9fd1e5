"""NVC on MuJoCo: the cart-pole swung up and balanced in MuJoCo's simulation of the same URDF.

The controller plans on its own model (semi-implicit Euler on Pinocchio's cart-pole) and acts on
another simulator: :class:`~nvc_pin.sim.plants.MujocoPlant` loads ``nvc_pin/urdf/cartpole.urdf`` into
MuJoCo (1 ms steps), applies the force through ``qfrc_applied`` over each 5 ms control period and
maps its state back by joint name. The controller is the robust setting,
:class:`~nvc_pin.systems.cartpole.CartPoleParams` (eq. (8) and Algorithm I on a pre-stabilised rollout
with an LQR terminal value); ``--paper`` uses Table II's setting instead, which does not invert
off its own model.

What you see (headless): every half second the pole's angle from upright and the cart's position,
then whether the pole is inverted (``|theta| < 0.1`` rad, ``|thetadot| < 0.5`` rad/s, ``|x_c| < 0.5``
m over the last second) and since when::

    pip install "nvc_pin[mujoco]"
    python demos/mujoco_plant.py [--duration 10] [--u-max 20] [--pole-mass 1.2]
"""

from __future__ import annotations

import argparse

import numpy as np

from nvc_pin import simulate
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc, initial_state, inversion_outcome, paper_state


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    ap.add_argument("--u-max", type=float, default=20.0, help="force limit [N] (default 20)")
    ap.add_argument("--pole-mass", type=float, default=1.0, help="MuJoCo's pole mass and inertia times this")
    ap.add_argument("--paper", action="store_true", help="Table II's setting instead of the robust one")
    args = ap.parse_args(argv)

    params = CartPoleParams.paper(u_max=args.u_max) if args.paper else CartPoleParams(u_max=args.u_max)
    controller = cartpole_nvc(params)
    robot = controller.problem.robot
    plant = make_plant("mujoco", robot, controller.dt, scale_mass={"pole": args.pole_mass})
    print(f"plant: {plant.describe()}")

    def report(i, t, x, u):
        if (i + 1) % 100 == 0:
            x_c, _, theta, _ = paper_state(x)[0]
            print(f"  t = {t + controller.dt:5.2f} s: theta = {theta:+.3f} rad, x_c = {x_c:+.3f} m, u = {u[0]:+6.2f} N")

    result = simulate(controller, initial_state(robot, np.pi), args.duration, plant=plant, callback=report)
    outcome = inversion_outcome(result)
    when = f", converged at {outcome['converged_at']:.2f} s" if outcome["success"] else ""
    print(f"{'INVERTED' if outcome['success'] else 'not inverted'}{when}; compute per step "
          f"{result.compute_ms()['median']:.2f} ms")
    return outcome


if __name__ == "__main__":
    main()
