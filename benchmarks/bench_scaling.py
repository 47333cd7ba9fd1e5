"""NVC and our iLQR per iteration against horizon N and model size nv, beside the bare-Pinocchio floor.

The same as ``nvc-pin bench scaling`` (:func:`nvc_pin.experiments.bench.scaling.bench_scaling`), on one problem
per row (same robot, cost, x0, horizon, dt, default control V = 0, the robot's limits):

- one NVC iteration = discrete adjoint (its derivative sweep reused from the previous
  iteration's line-search candidate) + eq. (8) + one line-search candidate;
- one iLQR iteration (:class:`nvc_pin.control.baselines.ilqr.ILQR`, compiled passes, ``mode =
  "unlimited"``, ``tol = 0``) = derivative sweep of the horizon (step Jacobians + cost
  derivatives) + Riccati backward pass with the box-QP feedforward + forward pass(es) of the
  line search ("fwd/it" in the table);
- the floor = one rollout plus one derivative sweep in a tight Python loop of Pinocchio calls.

Each update runs 5 accepted iterations (an update that does not is refused, and the row shows
why); times are medians per iteration. NVC/iLQR <= 0.5 is the paper's claim. Run:
``python benchmarks/bench_scaling.py [--repeats 20]``; prints two tables.
"""

from __future__ import annotations

import argparse

from nvc_pin.experiments.bench.scaling import bench_scaling, format_scaling


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(format_scaling(bench_scaling(args.repeats)))


if __name__ == "__main__":
    main()
