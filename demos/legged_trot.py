"""A quadruped of example-robot-data trots on MuJoCo under NVC at a commanded speed.

The controller plans on its own model: the URDF in Pinocchio, the feet of each trot phase held by
``pin.constraintDynamics`` (Baumgarte-stabilised point contacts) and each touchdown a plastic
impulse (``pin.impulseDynamics``), semi-implicit Euler at 10 ms over a 0.3 s horizon (three fifths
of a gait period), one NVC update (eq. (8), Algorithm I) per step on a rollout stabilised around the trot's
reference (footholds, swing paths, legs by inverse kinematics); between updates the plant follows
the plan with its gains at 1 kHz. The plant is MuJoCo loading the same URDF, with a free joint, foot
spheres, friction and a floor (:class:`~nvc_pin.sim.plants.mujoco_legged.MujocoLeggedPlant`);
``--base-mass`` makes its base heavier or lighter than the controller's model.

What you see (headless): every half second the base's forward position and speed, its height and the
feet on the ground; then whether it trotted the whole run, its mean forward speed after the 1 s speed
ramp, and the update's median time::

    pip install "nvc_pin[mujoco]"
    python demos/legged_trot.py [--robot go1|solo12|...] [--speed 0.3] [--duration 5] [--base-mass 1.1]
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from nvc_pin.experiments.legged.setup import legged_setup
from nvc_pin.systems.legged.robots import quadrupeds
from nvc_pin.systems.legged.run import run_legged


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=quadrupeds(), default="go1", help="the quadruped (default go1)")
    ap.add_argument("--speed", type=float, default=0.3, help="commanded forward speed [m/s] (default 0.3)")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5)")
    ap.add_argument("--base-mass", type=float, default=1.0, help="the plant's base mass x F (default 1)")
    args = ap.parse_args(argv)

    setup = legged_setup(args.robot, "trot", "mujoco", speed=args.speed, base_mass=args.base_mass)
    legged, plant = setup.legged, setup.plant
    nq = legged.robot.nq

    def show(i, t, x):
        if abs(t / 0.5 - round(t / 0.5)) < 1e-9:
            v = pin.Quaternion(x[3:7]).toRotationMatrix() @ x[nq : nq + 3]
            down = (plant.foot_forces()[:, 2] > 1e-6).astype(int).tolist()
            print(f"t = {t:4.1f} s  x {x[0]:6.3f} m  forward speed {v[0]:5.2f} m/s  height {x[2]:.3f} m  "
                  f"feet down {down}")

    print(f"{args.robot}: {legged.mass:.2f} kg, trot at {args.speed:g} m/s, plant base mass x {args.base_mass:g}")
    run = run_legged(legged, setup.controller, plant, args.duration, callback=show)
    out = {"trotted": not run.fell, "time_s": float(run.t[-1]), "mean_speed": run.mean_speed(1.0),
           "update_ms": float(1e3 * np.median(run.compute))}
    print(f"trotted: {out['trotted']} ({out['time_s']:.2f} s); mean forward speed after 1 s "
          f"{out['mean_speed']:.3f} m/s (commanded {args.speed:g}); update median {out['update_ms']:.1f} ms "
          f"(every {1e3 * setup.controller.period:g} ms)")
    return out


if __name__ == "__main__":
    main()
