"""NVC time per iteration against horizon N and model size nv, beside the bare-Pinocchio floor.

The same as ``nvc-pin bench scaling`` (:func:`nvc_pin.bench.bench_scaling`): one NVC
iteration = one derivative sweep + discrete adjoint + eq. (8) + one line-search cost
evaluation; the floor = one rollout plus one derivative sweep in a tight Python loop of
Pinocchio calls. Run: ``python benchmarks/bench_scaling.py [--repeats 20]``; prints two
tables (medians).
"""

from __future__ import annotations

import argparse

from nvc_pin.bench import bench_scaling, format_scaling


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(format_scaling(bench_scaling(args.repeats)))


if __name__ == "__main__":
    main()
