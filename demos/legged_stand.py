"""A quadruped of example-robot-data stands on MuJoCo under NVC and takes a push on its base.

The controller plans on its own model: the URDF in Pinocchio with the four feet held by
``pin.constraintDynamics`` (Baumgarte-stabilised point contacts), semi-implicit Euler at 20 ms over
a 0.5 s horizon, one NVC update (eq. (8), Algorithm I) every 20 ms on a rollout stabilised around the
standing reference; between updates the plant follows the plan with its gains at 1 kHz. The plant is
MuJoCo loading the same URDF, with a free joint, foot spheres, friction and a floor
(:class:`~nvc_pin.sim.plants.mujoco_legged.MujocoLeggedPlant`).

What you see (headless): every half second the base height, its tilt and the feet's normal forces;
the push (a 0.1 s horizontal force on the base, ``--push-mg`` times the robot's weight) at 1 s; then
whether the robot stood, its height and tilt errors at rest, and the update's median time::

    pip install "nvc_pin[mujoco]"
    python demos/legged_stand.py [--robot solo12|go1|...] [--duration 5] [--push-mg 0.2] [--angle 90]
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from nvc_pin.experiments.legged.setup import legged_setup
from nvc_pin.systems.legged.robots import quadrupeds
from nvc_pin.systems.legged.run import Push, run_legged


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=quadrupeds(), default="solo12", help="the quadruped (default solo12)")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5)")
    ap.add_argument("--push-mg", type=float, default=0.2, help="push force in the robot's weights (default 0.2)")
    ap.add_argument("--angle", type=float, default=0.0, help="push direction [deg], 0 = forward (default 0)")
    args = ap.parse_args(argv)

    setup = legged_setup(args.robot, "stand", "mujoco")
    legged, plant = setup.legged, setup.plant
    f = args.push_mg * legged.weight
    a = np.radians(args.angle)
    push = Push(min(1.0, 0.5 * args.duration), (f * np.cos(a), f * np.sin(a), 0.0))

    def show(i, t, x):
        if abs(t / 0.5 - round(t / 0.5)) < 1e-9:
            tilt = np.degrees(np.arccos(np.clip(pin.Quaternion(x[3:7]).toRotationMatrix()[2, 2], -1, 1)))
            print(f"t = {t:4.1f} s  base height {x[2]:.4f} m  tilt {tilt:5.2f} deg  "
                  f"normal forces {np.round(plant.foot_forces()[:, 2], 1).tolist()} N")

    print(f"{args.robot}: {legged.mass:.2f} kg, torque limits {legged.torque_limit.max():g} N m "
          f"({legged.torque_source}); push {f:.1f} N at {push.time:g} s for {push.duration:g} s, {args.angle:g} deg")
    run = run_legged(legged, setup.controller, plant, args.duration, pushes=[push], callback=show)
    rest = run.rest_errors(legged, window=min(1.0, 0.4 * args.duration))
    out = {"stood": not run.fell, "height_error_m": rest["height"], "tilt_deg": rest["tilt"],
           "update_ms": float(1e3 * np.median(run.compute))}
    print(f"stood: {out['stood']}; at rest: height error {1e3 * rest['height']:.1f} mm, tilt {rest['tilt']:.2f} deg; "
          f"update median {out['update_ms']:.1f} ms (every {1e3 * setup.controller.period:g} ms)")
    return out


if __name__ == "__main__":
    main()
