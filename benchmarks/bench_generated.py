"""The generated step per model: its size of C, its compile time, and its speed against
Pinocchio's compiled algorithms, per step of a horizon.

Prints one table measured in one run. Run:
``python benchmarks/bench_generated.py [--robots cartpole,biped3link,ur5] [--N 200] [--repeats 30]``.

The step and its vector-Jacobian product are compiled into a temporary cache (so the times are
those of a first use). The Jacobian is compiled even when its C exceeds
``nvc_pin.backends.generated.JAC_MAX_BYTES``, to show why such a Jacobian is not used: the sweep with it
is timed beside Pinocchio's (``computeABADerivatives`` per step).
"""

from __future__ import annotations

import argparse
import ctypes
import datetime
import os
import platform
import tempfile
import time

import numpy as np
import pinocchio as pin

from nvc_pin.backends import generated, native
from nvc_pin.dynamics.discretization import SemiImplicitEuler
from nvc_pin.experiments.bench.scaling import scaling_robot
from nvc_pin.experiments.bench.timing import median_ms
from nvc_pin.model.manifold import StateManifold


def measure(name: str, N: int, repeats: int) -> dict:
    robot = scaling_robot(name)
    gen_module = native.load("codegen")
    key = generated._key_of(robot.model)
    t0 = time.perf_counter()
    step = generated.GeneratedStep(gen_module, robot.model, key)  # into the temporary cache: a first use
    t_step = time.perf_counter() - t0
    t0 = time.perf_counter()
    jac_path = generated._compiled(gen_module, robot.model, key, "jac")  # no size cap: measured anyway
    t_jac = time.perf_counter() - t0
    jac_lib = ctypes.CDLL(jac_path)
    jac = generated._address(jac_lib, "nvc_jac")
    sizes = {part: os.path.getsize(os.path.join(os.environ["NVC_PIN_CACHE"], f"{part}_{key}.c"))
             for part in ("step", "jac")}

    S = StateManifold(robot)
    rng = np.random.default_rng(0)
    x0 = S.random_state(rng, 0.1)
    pin_disc = SemiImplicitEuler(robot, 0.005)
    mod = native.load()
    tau = np.zeros((N, robot.nv))
    n = robot.ndx
    X = np.zeros((N + 1, robot.nx))
    X[0] = x0
    Fx, Fu = np.zeros((N * n, n)), np.zeros((N * n, robot.nu))
    B = pin_disc.B
    us = 1e3 / N  # ms per horizon -> us per step
    return {
        "robot": name, "nv": robot.nv, "step_bytes": sizes["step"], "jac_bytes": sizes["jac"],
        "compile_step_s": t_step, "compile_jac_s": t_jac,
        "rollout_gen_us": us * median_ms(lambda: mod.rollout_generated(step.step, tau, 0.005, X), repeats),
        "rollout_pin_us": us * median_ms(lambda: mod.rollout(robot.model, pin_disc.data, tau, 0.005, X), repeats),
        "sweep_gen_us": us * median_ms(
            lambda: mod.sweep_generated(step.step, jac, tau, B, 0.005, 0, X, Fx, Fu), repeats),
        "sweep_pin_us": us * median_ms(
            lambda: mod.sweep(robot.model, pin_disc.data, tau, B, 0.005, 0, X, Fx, Fu, robot.is_flat), repeats),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="cartpole,biped3link,ur5", help="comma-separated (bench scaling's names)")
    ap.add_argument("--N", type=int, default=200, help="horizon of the timed sweeps")
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    if native.load() is None or native.load("codegen") is None:
        raise SystemExit(f"native modules unavailable: {native.status()['reason']}; {native.status('codegen')['reason']}")
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["NVC_PIN_CACHE"] = cache  # the native modules are loaded already: only the generated C goes here
        for name in args.robots.split(","):
            rows.append(measure(name.strip(), args.N, args.repeats))
    print(f"nvc_pin generated-step benchmark, N = {args.N}, {datetime.datetime.now().isoformat(timespec='seconds')}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, pin {pin.__version__}")
    print(f"{'robot':>12s} {'nv':>3s} {'step+vjp C':>11s} {'compile':>8s} {'jac C':>10s} {'compile':>8s} "
          f"{'rollout gen/pin [us/step]':>26s} {'sweep gen/pin [us/step]':>24s}")
    for r in rows:
        print(f"{r['robot']:>12s} {r['nv']:3d} {r['step_bytes'] / 1e3:9.0f}KB {r['compile_step_s']:7.1f}s "
              f"{r['jac_bytes'] / 1e3:8.0f}KB {r['compile_jac_s']:7.1f}s "
              f"{r['rollout_gen_us']:12.2f} / {r['rollout_pin_us']:<11.2f} {r['sweep_gen_us']:11.2f} / "
              f"{r['sweep_pin_us']:<10.2f}")
    print(f"(a Jacobian above {generated.JAC_MAX_BYTES // 1000} KB of C is not used: sweeps take Pinocchio's "
          "derivatives at the generated states)")


if __name__ == "__main__":
    main()
