"""Recorded control steps that every machine reproduces, and the bit-for-bit tool for refactoring.

**In the suite (any machine).** ``tests/data/same_numbers.npz`` holds checkpoints of the closed loops
of :data:`~tests.recorded_runs.RUNS` (every kind the figures use): at a few control steps of each run,
the state the controller measured and its loop state
(:meth:`~nvc_pin.control.base.RecedingHorizonController.snapshot`), with what the controller computed
there (:func:`~tests.recorded_runs.evaluate`): ``J`` and ``dJ/dU`` of the default plan, on the open
rollout and on NVC's feedback rollout, and one control update (the applied control, the new plan, its
``J``, status, iterations and backtracks). A closed loop of NVC amplifies rounding (another CPU's BLAS
kernels change a swing-up within a few steps), but one control step from a given state and plan is a
well-conditioned computation, away from the hanging cart-pole's symmetric rest: the recording keeps
only steps where a change of the measured state by :data:`NUDGE` (relative, about 100 times what
rounding does) in each of :data:`NUDGES` random directions moves every number by less than
:data:`CONDITION_RTOL` and changes no decision (accept or reject, iterations). Any machine must then
reproduce the numbers to :data:`CHECKPOINT_RTOL` (relative to each number's largest entry) and the
decisions exactly, while a change of the algorithm moves them by far more. The closed loops' outcomes (inverted or not, how fast,
falls, steps) are tests/test_closed_loop_outcomes.py's.

**By hand, on one machine (refactoring).** A change of structure must not change a number::

    python tests/test_same_numbers.py --record   # before the change: the runs' states, bit for bit
    python tests/test_same_numbers.py --check    # after it: every run equal bit for bit (exit 1 if not)

(``build/same_numbers_bitwise.npz``, with the machine's fingerprint: bits compare only on the machine
and library versions that recorded them.) ``--record-checkpoints`` rewrites the suite's file; do it
only when a change of numbers is meant, and say so in the commit.
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

if __package__ in (None, ""):  # run as a script: make `tests` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.recorded_runs import (  # noqa: E402
    DECISIONS,
    NEEDS_MUJOCO,
    NUMBERS,
    RUNS,
    Checkpoint,
    Recorder,
    evaluate,
    gap,
    nudged_states,
)

CHECKPOINTS = Path(__file__).parent / "data" / "same_numbers.npz"
BITWISE = Path(__file__).resolve().parents[1] / "build" / "same_numbers_bitwise.npz"

#: a checkpoint's numbers on any machine, relative to each number's largest entry
CHECKPOINT_RTOL = 1e-9
#: the relative change of the measured state that probes a step's conditioning at recording: about
#: 100 times the effective input change that another machine's rounding makes (a few ulps per
#: operation, accumulated over a horizon: ~1e-14)
NUDGE = 1e-12
#: random directions of :data:`NUDGE` tried per candidate step
NUDGES = 6
#: a recorded step moves by less than this under each nudge and changes no decision, so rounding
#: (100 times smaller than the nudge) moves it by ~1e-10, a tenth of :data:`CHECKPOINT_RTOL`
CONDITION_RTOL = 1e-8
#: where in each run a checkpoint is looked for: the first well-conditioned step at or after each
#: fraction of the run
CHECKPOINT_AT = (0.0, 0.5)
#: mantissa bits kept of the recorded numbers (the loop states are kept whole): 40 bits are a
#: relative 1e-12, a thousandth of :data:`CHECKPOINT_RTOL`, and the file compresses to half
KEPT_BITS = 40


def rounded(value) -> np.ndarray:
    """``value`` as an array, floats with their mantissa cut to :data:`KEPT_BITS` bits."""
    arr = np.asarray(value)
    if arr.dtype != np.float64:
        return arr
    mask = np.uint64(((1 << 64) - 1) ^ ((1 << (52 - KEPT_BITS)) - 1))
    return (np.ascontiguousarray(arr).view(np.uint64) & mask).view(np.float64)


def fingerprint() -> dict:
    """What decides the last digits: the CPU, numpy's BLAS kernels, the Python and numeric libraries."""
    import os

    import pinocchio

    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        cpu = platform.processor()
    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:
        mj = None
    return {"cpu": cpu, "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"), "python": platform.python_version(),
            "numpy": np.__version__, "pinocchio": pinocchio.__version__, "mujoco": mj}


# ------------------------------------------------------------------ checkpoints: record and load
def choose_checkpoints(name: str) -> list[tuple[Checkpoint, dict, float]]:
    """Run ``name`` and pick its well-conditioned steps (see the module): ``(checkpoint, numbers,
    worst nudged gap)`` for each fraction of :data:`CHECKPOINT_AT`."""
    setup = RUNS[name]()
    recorder = Recorder(setup)
    setup.run(recorder)
    replay = RUNS[name]()
    steps = recorder.checkpoints
    chosen: list[tuple[Checkpoint, dict, float]] = []
    for fraction in CHECKPOINT_AT:
        for cp in steps[int(fraction * len(steps)):]:
            if any(cp.step == c.step for c, _, _ in chosen):
                continue
            want = evaluate(replay, cp)
            if gap(evaluate(replay, cp), want) != 0.0:
                continue  # not even repeatable in one process
            worst = max(gap(evaluate(replay, cp, y), want)
                        for y in nudged_states(replay, cp.y, NUDGES, NUDGE, seed=cp.step))
            if worst < CONDITION_RTOL:
                chosen.append((cp, want, worst))
                break
    return chosen


def _split(entries: dict) -> tuple[dict, dict]:
    """``(scalars, arrays)``: entries of one value as Python numbers (JSON keeps a float's bits), the rest."""
    scalars, arrays = {}, {}
    for key, value in entries.items():
        arr = np.asarray(value)
        if arr.size == 1 and arr.ndim <= 1:
            scalars[key] = arr.item()
        else:
            arrays[key] = arr
    return scalars, arrays


def record_checkpoints(names) -> None:
    """Rewrite :data:`CHECKPOINTS` (only ``names``' entries, keeping the others). Per checkpoint
    ``<run>/<i>/``: ``scalars`` (JSON: step, time, the nudged gap and the one-value entries), ``y``,
    ``state/<entry>`` (the loop state, whole) and ``out/<number>`` (cut to :data:`KEPT_BITS`)."""
    arrays = {}
    if CHECKPOINTS.exists():
        with np.load(CHECKPOINTS) as old:
            arrays = {k: old[k] for k in old.files if k.split("/")[0] not in names}
    for name in names:
        chosen = choose_checkpoints(name)
        for i, (cp, numbers, worst) in enumerate(chosen):
            head = f"{name}/{i}"
            state_scalars, state_arrays = _split(cp.state)
            out_scalars, out_arrays = _split(numbers)
            scalars = {"step": cp.step, "t": cp.t, "nudged_gap": worst, "state": state_scalars, "out": out_scalars}
            arrays[f"{head}/scalars"] = np.array(json.dumps(scalars))
            arrays[f"{head}/y"] = cp.y
            arrays.update({f"{head}/state/{k}": v for k, v in state_arrays.items()})
            arrays.update({f"{head}/out/{k}": rounded(v) for k, v in out_arrays.items()})
        print(f"{name}: checkpoints at steps {[cp.step for cp, _, _ in chosen]}, worst nudged gap "
              f"{max((w for _, _, w in chosen), default=float('nan')):.1e}", flush=True)
    arrays["fingerprint"] = np.array(json.dumps(fingerprint()))
    CHECKPOINTS.parent.mkdir(exist_ok=True)
    np.savez_compressed(CHECKPOINTS, **arrays)


def load_checkpoints(data: dict, name: str) -> list[tuple[Checkpoint, dict]]:
    """The recorded ``(checkpoint, numbers)`` of run ``name``."""
    out = []
    i = 0
    while f"{name}/{i}/scalars" in data:
        head = f"{name}/{i}/"
        scalars = json.loads(str(data[head + "scalars"]))
        state = {k[len(head) + 6:]: v for k, v in data.items() if k.startswith(head + "state/")}
        state.update({k: np.array(v) for k, v in scalars["state"].items()})
        numbers = {k[len(head) + 4:]: v for k, v in data.items() if k.startswith(head + "out/")}
        numbers.update(scalars["out"])
        out.append((Checkpoint(scalars["step"], scalars["t"], data[head + "y"], state), numbers))
        i += 1
    return out


@pytest.fixture(scope="module")
def recorded():
    with np.load(CHECKPOINTS) as data:
        return {k: data[k] for k in data.files}


# ------------------------------------------------------------------ the tests
@pytest.mark.parametrize("name", list(RUNS))
def test_recorded_control_steps_are_reproduced(name, recorded):
    if name in NEEDS_MUJOCO:
        pytest.importorskip("mujoco")
    checkpoints = load_checkpoints(recorded, name)
    assert len(checkpoints) >= 2 and any(cp.step > 0 for cp, _ in checkpoints), \
        f"{name}: the recording needs a first step and a later one"
    setup = RUNS[name]()
    for cp, want in checkpoints:
        got = evaluate(setup, cp)
        where = f"{name}, control step {cp.step} (t = {cp.t:.3f} s)"
        for key in DECISIONS:
            assert got[key] == want[key], f"{where}: {key} = {got[key]!r}, recorded {want[key]!r}"
        for key in NUMBERS:
            if key in want:
                scale = max(float(np.abs(want[key]).max(initial=0.0)), 1e-300)
                np.testing.assert_allclose(got[key], want[key], rtol=0, atol=CHECKPOINT_RTOL * scale,
                                           err_msg=f"{where}: {key}")


# ------------------------------------------------------------------ the bit-for-bit tool
def _arrays(name: str) -> dict:
    setup = RUNS[name]()
    return {k: np.asarray(v) for k, v in setup.run(setup.controller).items()}


def record_bitwise() -> None:
    """Write :data:`BITWISE`: every run's arrays and the machine's fingerprint."""
    arrays = {"fingerprint": np.array(json.dumps(fingerprint()))}
    for name in RUNS:
        arrays.update({f"{name}/{k}": v for k, v in _arrays(name).items()})
        print(f"recorded {name}", flush=True)
    BITWISE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(BITWISE, **arrays)
    print(f"wrote {BITWISE}")


def check_bitwise() -> int:
    """Compare every run with :data:`BITWISE` bit for bit; 0 when all are equal, else 1."""
    if not BITWISE.exists():
        print(f"no {BITWISE}: run python tests/test_same_numbers.py --record first (before the change)")
        return 1
    with np.load(BITWISE) as ref:
        want = {k: ref[k] for k in ref.files}
    recorded_on = json.loads(str(want["fingerprint"]))
    if recorded_on != fingerprint():
        print(f"warning: recorded on {recorded_on}, this is {fingerprint()}: bits differ across machines")
    failed = 0
    for name in RUNS:
        for key, value in _arrays(name).items():
            ref = want.get(f"{name}/{key}")
            if ref is None or ref.shape != value.shape:
                print(f"{name}/{key}: shape {value.shape}, recorded {None if ref is None else ref.shape}")
                failed += 1
                continue
            rows = np.flatnonzero((value != ref).reshape(len(value), -1).any(axis=1))
            if rows.size:
                failed += 1
                print(f"{name}/{key}: differs from step {rows[0]} on ({rows.size} of {len(value)} steps)")
        print(f"checked {name}", flush=True)
    print("all runs equal bit for bit" if not failed else f"{failed} arrays differ")
    return int(failed > 0)


if __name__ == "__main__":
    command = sys.argv[1:2]
    if command == ["--record"]:
        record_bitwise()
    elif command == ["--check"]:
        sys.exit(check_bitwise())
    elif command == ["--record-checkpoints"]:
        record_checkpoints(sys.argv[2].split(",") if len(sys.argv) > 2 else list(RUNS))
    else:
        sys.exit("usage: python tests/test_same_numbers.py --record | --check | --record-checkpoints [NAME,...]")
