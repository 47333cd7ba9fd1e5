"""Wall-clock timing of the benchmarks: the machine's line, medians of repeated calls, and the
bare-Pinocchio floor of a horizon. Every time is in milliseconds."""

from __future__ import annotations

import datetime
import os
import platform
import time
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin


def machine_line() -> str:
    """One line: date, processor, cores, load average, Pinocchio, native status."""
    from ...backends import native

    nat = "yes" if native.load() is not None else native.status()["reason"]
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, load average {load}, pin {pin.__version__}, native loops: {nat}")


def median_ms(f: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``f()`` [ms] over ``repeats`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        f()
    ts = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        f()
        ts[i] = time.perf_counter() - t0
    return 1e3 * float(np.median(ts))


def alternating_medians_ms(fs: Sequence[Callable[[], object]], repeats: int) -> list[float]:
    """Median wall time [ms] of each of ``fs`` over ``repeats`` rounds that call them in turn,
    so that a change of the machine's speed during the measurement hits all of them alike."""
    ts = np.empty((repeats, len(fs)))
    for i in range(repeats):
        for j, f in enumerate(fs):
            t0 = time.perf_counter()
            f()
            ts[i, j] = time.perf_counter() - t0
    return [1e3 * float(m) for m in np.median(ts, axis=0)]


def python_floor_ms(robot, x0: np.ndarray, U: np.ndarray, dt: float, repeats: int) -> float:
    """One rollout (``pin.aba`` + ``pin.integrate`` per step) plus one derivative sweep
    (``pin.computeABADerivatives`` + ``pin.integrate``) of ``len(U)`` steps of ``dt`` [s] in a
    tight Python loop [ms]: what any Python controller that rolls out and differentiates pays."""
    model, data = robot.model, robot.model.createData()
    tau = U @ robot.actuation.T
    nq = robot.nq

    def sweeps():
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            v = v + dt * pin.aba(model, data, q, v, tau[k])
            q = pin.integrate(model, q, dt * v)
        q, v = x0[:nq].copy(), x0[nq:].copy()
        for k in range(U.shape[0]):
            pin.computeABADerivatives(model, data, q, v, tau[k])
            v = v + dt * data.ddq
            q = pin.integrate(model, q, dt * v)

    return median_ms(sweeps, repeats)
