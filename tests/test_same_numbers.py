"""Closed loops against recorded states: a change of structure must not change a number.

``tests/data/closed_loop_reference.npz`` holds the states and controls of short closed loops of
every kind the figures use (the cart-pole's robust and Table II NVC, the Python reference loop,
the baselines, noise and delay, MuJoCo; the biped on the hybrid plant, with a torso kick and on
MuJoCo; a UR5 reach), recorded by this module::

    python tests/test_same_numbers.py --record

On the machine and library versions that recorded them (the file keeps a fingerprint) the runs
must match bit for bit. Elsewhere, BLAS kernels round differently, and these closed loops do not
forgive it: a change of 1e-15 in one initial velocity moves the NVC swing-ups and the biped's walk
by O(1) within a second (the line search's accept / reject decisions flip, and the cart-pole
hanging at rest picks its swing direction by rounding). So each run also records its trusted
prefix, measured by :func:`trusted_steps`: half the steps for which that 1e-15 change stays below
``OTHER_MACHINE_RTOL``. Off the recording machine the states and controls of the trusted prefix
must match to ``OTHER_MACHINE_RTOL`` (a change of the algorithm moves the first steps by far more).
Re-record only when a change of numbers is meant, and say so in the commit.
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

REFERENCE = Path(__file__).parent / "data" / "closed_loop_reference.npz"

#: relative tolerance (of each array's largest entry) off the recording machine
OTHER_MACHINE_RTOL = 1e-9
#: the change of the last initial state entry that stands for another machine's rounding
NUDGE = 1e-15
#: why a run is left out off the recording machine (tests/conftest.py's ALLOWED_SKIPS lets CI skip it)
OFF_MACHINE_SKIP = "off the recording machine, rounding decides this run within its first steps"


def fingerprint() -> dict:
    """What decides the last digits: the CPU, the Python and the numeric libraries."""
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
    return {"cpu": cpu, "python": platform.python_version(), "numpy": np.__version__,
            "pinocchio": pinocchio.__version__, "mujoco": mj}


# ------------------------------------------------------------------ the runs


def _cartpole(name: str, seconds: float, plant: str = "rk4", paper: bool = False, noise=None, delay: int = 0,
              compiled: bool = True, theta0: float = np.pi, **overrides) -> dict:
    from nvc_pin.sim.closed_loop import simulate
    from nvc_pin.sim.plants import make_plant
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_controller, initial_state

    p = CartPoleParams.paper() if paper else CartPoleParams()
    ctl = cartpole_controller(name, p, **overrides)
    if not compiled:
        ctl.use_compiled_update = False
    robot = ctl.problem.robot
    built = make_plant(plant, robot, ctl.dt)
    res = simulate(ctl, initial_state(robot, theta0), seconds, plant=built, noise=noise, noise_seed=3, delay=delay)
    return {"states": res.states, "controls": res.controls, "costs": res.costs}


def _biped(seconds: float, **params) -> dict:
    from nvc_pin.experiments.biped.walk import BipedParams, run_biped

    kick = params.pop("torso_kick", None)
    every = params.pop("every", None)
    params.setdefault("iterations", 1)  # recorded with the paper's one iteration per control step
    run, _ = run_biped(seconds, torso_kick=kick, every=every, params=BipedParams(**params), progress=False)
    return {"states": run.states, "controls": run.controls, "contact_forces": run.contact_forces}


def _reach(seconds: float) -> dict:
    from nvc_pin.model.robot import Robot
    from nvc_pin.systems.reach.run import run_reach

    robot = Robot.from_example_robot_data("ur5", load_visuals=False)
    run = run_reach(robot, [0.3, -1.2, 1.0, -0.5, 0.8, 0.2], duration=seconds)
    return {"states": run.result.states, "controls": run.result.controls}


#: name -> the run (short: the whole file runs in about a minute)
RUNS = {
    "cartpole_nvc": lambda: _cartpole("nvc", 2.5),
    "cartpole_nvc_python_loop": lambda: _cartpole("nvc", 0.3, compiled=False),
    "cartpole_nvc_paper": lambda: _cartpole("nvc", 0.5, paper=True),
    "cartpole_nvc_5N": lambda: _cartpole("nvc", 0.5, u_max=5.0),
    "cartpole_nvc_noise_delay": lambda: _cartpole("nvc", 0.5, noise=[0.001, 0.002, 0.01, 0.02], delay=1),
    "cartpole_nvc_mujoco": lambda: _cartpole("nvc", 0.5, plant="mujoco"),
    "cartpole_ilqr": lambda: _cartpole("ilqr", 0.5),
    "cartpole_sac": lambda: _cartpole("sac", 0.3, paper=True),
    "cartpole_gd": lambda: _cartpole("gd", 0.2, paper=True),
    "cartpole_cg": lambda: _cartpole("cg", 0.2, paper=True),
    # from 2.6 rad (not hanging at rest, where rounding picks the swing direction): other machines can check these
    "cartpole_nvc_from_2.6": lambda: _cartpole("nvc", 1.0, theta0=2.6),
    "cartpole_nvc_paper_from_2.6": lambda: _cartpole("nvc", 0.5, paper=True, theta0=2.6),
    "cartpole_ilqr_from_2.6": lambda: _cartpole("ilqr", 0.5, theta0=2.6),
    "cartpole_sac_from_2.6": lambda: _cartpole("sac", 0.3, paper=True, theta0=2.6),
    "cartpole_gd_from_2.6": lambda: _cartpole("gd", 0.2, paper=True, theta0=2.6),
    "cartpole_cg_from_2.6": lambda: _cartpole("cg", 0.2, paper=True, theta0=2.6),
    "biped": lambda: _biped(2.5),
    "biped_kick": lambda: _biped(1.5, torso_kick=-0.15, every=0.5, horizon=0.7),
    "biped_start": lambda: _biped(1.0, startup="predict", backward_steps=True, startup_predict=1.0, startup_touchdowns=1),
    "biped_mujoco": lambda: _biped(1.0, plant="mujoco"),
    "reach_ur5": lambda: _reach(0.3),
}


def _relative_gap(a: dict, b: dict) -> np.ndarray:
    """Per control step, the largest difference of states and controls relative to each array's scale."""
    X = np.abs(a["states"] - b["states"])[1:].max(axis=1) / max(float(np.abs(a["states"]).max()), 1.0)
    U = np.abs(a["controls"] - b["controls"]).max(axis=1) / max(float(np.abs(a["controls"]).max()), 1.0)
    return np.maximum(X, U)


def trusted_steps(name: str, run: dict) -> int:
    """Half the control steps of ``run`` before the same run from an initial state changed by
    :data:`NUDGE` departs from it by more than :data:`OTHER_MACHINE_RTOL`."""
    from nvc_pin.sim import closed_loop

    checked = closed_loop._checked_start

    def nudged(controller, x0, duration, max_velocity):
        x, steps = checked(controller, x0, duration, max_velocity)
        x = x.copy()
        x[-1] += NUDGE
        return x, steps

    closed_loop._checked_start = nudged
    try:
        other = RUNS[name]()
    finally:
        closed_loop._checked_start = checked
    gap = _relative_gap(run, other)
    off = np.flatnonzero(gap > OTHER_MACHINE_RTOL)
    return int((off[0] if off.size else gap.size) // 2)


def record(names=None) -> None:
    """Write the reference file: every run of :data:`RUNS` (or only its trusted prefixes for
    ``names``, keeping the recorded runs)."""
    arrays = {}
    if names is not None:
        with np.load(REFERENCE) as ref:
            arrays = {k: ref[k] for k in ref.files}
    for name, run in RUNS.items():
        if names is not None and name not in names:
            continue
        got = {k: np.asarray(v) for k, v in run().items()}
        if names is None:
            arrays.update({f"{name}/{key}": value for key, value in got.items()})
        else:
            assert all(np.array_equal(v, arrays[f"{name}/{k}"]) for k, v in got.items()), f"{name} changed"
        arrays[f"{name}/trusted_steps"] = np.array(trusted_steps(name, got))
        print(f"recorded {name}: {int(arrays[f'{name}/trusted_steps'])} trusted steps", flush=True)
    if names is None:
        arrays["fingerprint"] = np.array(json.dumps(fingerprint()))
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)


# ------------------------------------------------------------------ the test


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as ref:
        return {k: ref[k] for k in ref.files}


@pytest.mark.parametrize("name", list(RUNS))
def test_closed_loop_states_are_the_recorded_ones(name, reference):
    from nvc_pin.backends import native

    if name.startswith(("cartpole_nvc_mujoco", "biped_mujoco")):
        pytest.importorskip("mujoco")
    got = RUNS[name]()
    assert native.load("euler_sweeps") is not None, "the reference was recorded with the compiled modules"
    same_machine = json.loads(str(reference["fingerprint"])) == fingerprint()
    trusted = int(reference[f"{name}/trusted_steps"])
    if not same_machine and trusted < 3:
        pytest.skip(f"{name}: {OFF_MACHINE_SKIP} ({trusted} trusted steps)")
    for key, value in got.items():
        want = reference[f"{name}/{key}"]
        assert value.shape == want.shape, f"{name}/{key}: {value.shape} steps, recorded {want.shape}"
        if same_machine:
            diff = np.flatnonzero(np.asarray(value) != want)
            assert diff.size == 0, f"{name}/{key}: {diff.size} entries differ, first at {diff[:5]}"
        else:
            scale = float(np.abs(want).max(initial=1.0))
            np.testing.assert_allclose(value[: trusted + 1], want[: trusted + 1], rtol=0,
                                       atol=OTHER_MACHINE_RTOL * scale, err_msg=f"{name}/{key} (trusted prefix)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--record"]:
        record()
    elif sys.argv[1:2] == ["--trusted"]:  # the trusted prefixes of the recorded runs (which must not change)
        record(sys.argv[2].split(",") if len(sys.argv) > 2 else list(RUNS))
    else:
        sys.exit("usage: python tests/test_same_numbers.py --record | --trusted [NAME,...]")
