"""The biped's stance step: the contact solve of the floating model against the chain pinned at the
stance toe (:mod:`nvc_pin.systems.biped.pinned`), per call.

Rows (median microseconds per call over ``--calls`` calls, one process, from Python; the calls'
own Python overhead, about a microsecond, is in every row):

* ``pin.constraintDynamics``: the floating model (5 coordinates) with the stance contact, the
  proximal settings of :class:`~nvc_pin.dynamics.hybrid.contact.StanceDynamics`;
* ``+ computeConstraintDynamicsDerivatives``: the same with its derivatives;
* ``pin.aba`` on the pinned chain (3 coordinates), and ``computeABADerivatives`` on it;
* the generated semi-implicit Euler step of the pinned chain
  (:mod:`nvc_pin.backends.generated`), when the code generator is built.

The ratios say what a stance step on the pinned chain saves; the compiled loops of the biped's
controller (:class:`~nvc_pin.systems.biped.pinned.PinnedStance` in ``hybrid_sweeps.cpp``) call the
generated step and its Jacobian from C++, without the Python overhead. Run:
``python benchmarks/bench_stance.py [--calls 5000]``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import numpy as np
import pinocchio as pin

from nvc_pin.backends import native
from nvc_pin.dynamics.hybrid.contact import StanceDynamics
from nvc_pin.systems.biped import model as biped
from nvc_pin.systems.biped.pinned import from_pinned, pinned_forces, pinned_stance_model, to_pinned


def median_us(f, calls: int) -> float:
    """Median wall time of ``f()`` [us] over ``calls`` calls."""
    t = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        f()
        t[i] = time.perf_counter() - t0
    return float(np.median(t) * 1e6)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=5000, help="calls per row")
    args = ap.parse_args()
    if args.calls < 1:
        print(f"--calls {args.calls}: expected at least 1", file=sys.stderr)
        return 2
    robot = biped.make_robot()
    stance = StanceDynamics(robot.model, robot.actuation, biped.STANCE_FRAME)
    chain = pinned_stance_model(robot)
    data = chain.createData()
    x = from_pinned(np.array([0.25, -0.5, 0.1]), np.array([0.8, -1.0, 0.3]), np.array([0.4, 0.0]))
    u = np.array([6.0, -4.0])
    q, v, tau = x[:5], x[5:], robot.actuation @ u
    q_p, v_p = to_pinned(x)
    tau_p = pinned_forces(tau)
    rows = [
        ("pin.constraintDynamics (floating, 5 dof, contact)", lambda: stance.acceleration(q, v, u)),
        ("  + computeConstraintDynamicsDerivatives", lambda: stance.derivatives(q, v, u)),
        ("pin.aba (pinned chain, 3 dof)", lambda: pin.aba(chain, data, q_p, v_p, tau_p)),
        ("  + computeABADerivatives", lambda: pin.computeABADerivatives(chain, data, q_p, v_p, tau_p)),
    ]
    if native.load("codegen") is not None and native.load("euler_sweeps") is not None:
        from nvc_pin.backends.generated import generated_step

        gen = generated_step(chain, True)
        if gen is not None:
            sweeps = native.load("euler_sweeps")
            xp = np.concatenate([q_p, v_p])
            rows.append(("generated Euler step (pinned chain)",
                         lambda: sweeps.step_generated(gen.step, xp, tau_p, 0.01)))
    print(f"{platform.machine()}, pin {pin.__version__}, {args.calls} calls per row")
    print(f"{'':52s} {'us per call':>11s} {'/ constraintDynamics':>21s}")
    base = None
    for name, f in rows:
        us = median_us(f, args.calls)
        base = us if base is None else base
        print(f"{name:52s} {us:11.2f} {us / base:21.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
