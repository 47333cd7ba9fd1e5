"""NVC time per iteration against horizon N and model size nv, beside the bare-Pinocchio floor.

One NVC iteration = one derivative sweep + discrete adjoint + eq. (8) + one line-search cost
evaluation (the full step is forced to be accepted by a tiny gamma, so every iteration does
the same work). The floor = one rollout (``pin.aba`` + ``pin.integrate`` per step) plus one
derivative sweep (``pin.computeABADerivatives`` + ``pin.integrate``) in a tight Python loop.
Run: ``python benchmarks/bench_scaling.py [--repeats 20]``; prints two tables (medians).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys

import numpy as np
import pinocchio as pin

from nvc_pin import native
from nvc_pin.controllers import NVC
from nvc_pin.cost import QuadraticCost
from nvc_pin.manifold import StateManifold
from nvc_pin.problem import ControlProblem
from nvc_pin.robot import Robot
from nvc_pin.robots import project_urdf

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_cartpole import median_ms as _median_ms  # noqa: E402


def median_ms(f, repeats):
    """Median wall time of ``f()`` [ms] after one warm-up call."""
    f()
    return _median_ms(f, repeats)


def floor_ms(robot, x0, U, dt, repeats):
    model, data = robot.model, robot.model.createData()
    tau = U @ robot.actuation.T
    nq = robot.nq

    def sweep():
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            v = v + dt * pin.aba(model, data, q, v, tau[k])
            q = pin.integrate(model, q, dt * v)
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            pin.computeABADerivatives(model, data, q, v, tau[k])
            v = v + dt * data.ddq
            q = pin.integrate(model, q, dt * v)

    return median_ms(sweep, repeats)


def case(robot, N, dt, repeats, use_native=True):
    rng = np.random.default_rng(0)
    S = StateManifold(robot)
    cost = QuadraticCost(robot, Q=1.0, x_goal=S.random_state(rng, 0.0), P=1.0)
    from nvc_pin.discretization import SemiImplicitEuler

    problem = ControlProblem(robot, cost, N * dt, dt, discretization=SemiImplicitEuler(robot, dt, native=use_native))
    ctl = NVC(problem, R=1.0, gamma=1e-9, max_backtracks=0)
    x0 = S.random_state(rng, 0.1)
    V = np.zeros((N, robot.nu))
    t_it = median_ms(lambda: ctl.improve(x0, V), repeats)
    return t_it, floor_ms(robot, x0, V, dt, max(3, repeats // 2))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    st = native.load() is not None
    print(f"nvc_pin scaling benchmark, {datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, pin {pin.__version__}, native sweeps: {'yes' if st else native.status()['reason']}")
    cart = Robot.from_urdf(project_urdf("cartpole"), ["slider"])
    print("\nA. cart-pole, dt = 0.005 s: time per NVC iteration against N")
    print(f"{'N':>6s} {'NVC [ms]':>10s} {'NVC py [ms]':>12s} {'floor [ms]':>11s} {'NVC/floor':>10s} {'us/step':>8s}")
    for N in (100, 200, 440, 1000, 2000):
        t, fl = case(cart, N, 0.005, args.repeats)
        tp, _ = case(cart, N, 0.005, max(3, args.repeats // 4), use_native=False)
        print(f"{N:6d} {t:10.3f} {tp:12.3f} {fl:11.3f} {t / fl:10.2f} {1e3 * t / N:8.2f}")
    print("\nB. N = 200, dt = 0.01 s: time per NVC iteration against model size")
    print(f"{'robot':>14s} {'nv':>4s} {'NVC [ms]':>10s} {'floor [ms]':>11s} {'NVC/floor':>10s}")
    robots = [("cartpole", cart)]
    for name in ("ur5", "panda", "talos_arm", "solo12", "talos"):
        robots.append((name, Robot.from_example_robot_data(name, load_visuals=False)))
    try:
        from nvc_pin import biped

        robots.insert(1, ("biped3link", biped.make_robot()))
    except Exception:  # the biped factory is optional here
        pass
    for name, robot in robots:
        t, fl = case(robot, 200, 0.01, max(3, args.repeats // 2))
        print(f"{name:>14s} {robot.nv:4d} {t:10.3f} {fl:11.3f} {t / fl:10.2f}")


if __name__ == "__main__":
    main()
