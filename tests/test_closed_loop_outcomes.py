"""Closed-loop outcomes that any machine reproduces: inverted or not, how fast, falls, steps, reached.

A closed loop of NVC is chaotic in its last digits (the line search's accept / reject decisions
amplify rounding: another CPU's BLAS kernels change a swing-up within a few steps), so a run is
compared by what it achieved, not by its states. Each case states its outcome and a window for its
time (or its step count), set from the spread measured over 48 runs: 16 starts, the recorded one and
15 with the initial velocities changed by random amounts of 1e-15 to 1e-10, under each of numpy's
OpenBLAS kernels ``Prescott``, ``Haswell`` and ``SkylakeX`` (AMD EPYC). Another machine's rounding
is one more such start. The windows are the measured range widened by half its width on each side
(at least :data:`MIN_WIDENING`); the outcomes held in all 48 runs. Re-measure a case with::

    OPENBLAS_CORETYPE=Haswell python tests/test_closed_loop_outcomes.py CASE [CASE ...]

(one kernel per process: OpenBLAS reads the variable when it loads). The controllers whose outcome
is itself a matter of rounding are left out (:data:`LEFT_OUT`, with what was measured; steepest
descent and conjugate gradient at Table II, of which 0 to 5 of 16 starts invert, are not cases);
their control steps are checked by tests/test_same_numbers.py.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

#: the least widening of a measured window on each side [s] or [steps]
MIN_WIDENING = {"time": 0.1, "steps": 1}


@dataclass(frozen=True)
class Outcome:
    """What one run achieved: ``success`` (inverted / walking without a fall / reached), ``time``
    [s] (to invert or to reach; ``None`` when it did not) and ``steps`` (the biped's touchdowns)."""

    success: bool
    time: float | None = None
    steps: int | None = None


@dataclass(frozen=True)
class Case:
    """One closed loop and what it must achieve.

    Attributes:
        run: ``run(dv)`` runs it from its initial state with the velocities changed by ``dv``.
        success: the outcome expected in every run.
        measured: the range of ``time`` (or ``steps``) over the 48 measured runs, ``None`` when
            the run does not succeed.
        kind: ``"time"`` or ``"steps"``.
    """

    run: Callable[[np.ndarray | None], Outcome]
    success: bool
    measured: tuple[float, float] | None = None
    kind: str = "time"

    def window(self) -> tuple[float, float]:
        """The measured range widened by half its width on each side (at least :data:`MIN_WIDENING`)."""
        lo, hi = self.measured
        pad = max(0.5 * (hi - lo), MIN_WIDENING[self.kind])
        return lo - pad, hi + pad


def _cartpole(name: str, seconds: float, paper: bool = False, plant: str = "rk4", theta0: float = np.pi,
              noise=None, delay: int = 0, **overrides) -> Callable[[np.ndarray | None], Outcome]:
    def run(dv: np.ndarray | None) -> Outcome:
        from nvc_pin.sim.closed_loop import simulate
        from nvc_pin.sim.plants import make_plant
        from nvc_pin.systems.cartpole import CartPoleParams, cartpole_controller, initial_state, inversion_outcome

        ctl = cartpole_controller(name, CartPoleParams.paper() if paper else CartPoleParams(), **overrides)
        robot = ctl.problem.robot
        x0 = initial_state(robot, theta0)
        if dv is not None:
            x0[robot.nq:] += dv[: robot.nv]
        result = simulate(ctl, x0, seconds, plant=make_plant(plant, robot, ctl.dt), noise=noise, noise_seed=3,
                          delay=delay)
        o = inversion_outcome(result)
        return Outcome(o["success"], o["converged_at"])

    return run


def _biped(seconds: float, torso_kick: float | None = None, every: float | None = None, **params):
    def run(dv: np.ndarray | None) -> Outcome:
        from nvc_pin.experiments.biped.walk import BipedParams, run_biped
        from nvc_pin.systems.biped import model as biped

        x0 = biped.standing_state()
        if dv is not None:
            x0[5:] += dv[:5]
        _, s = run_biped(seconds, torso_kick=torso_kick, every=every, params=BipedParams(**params), x0=x0,
                         progress=False)
        return Outcome(not s["fell"], steps=s["steps"])

    return run


def _reach(seconds: float):
    def run(dv: np.ndarray | None) -> Outcome:
        from nvc_pin.model.robot import Robot
        from nvc_pin.sim.closed_loop import simulate
        from nvc_pin.sim.plants import PlantSpec
        from nvc_pin.systems.reach.outcome import reach_outcome
        from nvc_pin.systems.reach.problem import reach_problem

        robot = Robot.from_example_robot_data("ur5", load_visuals=False)
        reach = reach_problem(robot, [0.3, -1.2, 1.0, -0.5, 0.8, 0.2])
        x0 = reach.x_start.copy()
        if dv is not None:
            x0[robot.nq:] += dv[: robot.nv]
        spec = PlantSpec(kind="rk4")
        result = simulate(reach.controller(), x0, seconds, plant=spec.build(robot, reach.problem.dt),
                          **spec.sim_options())
        o = reach_outcome(result, reach.x_goal)
        return Outcome(o.reached, o.time_to_goal)

    return run


NOISE = [0.001, 0.002, 0.01, 0.02]

#: name -> case, with the range measured as the module's notes say
CASES: dict[str, Case] = {
    # the robust NVC (CartPoleParams()) from hanging at rest, on plants that are not its model; its
    # ranges also hold 32 runs of the compiled first step (16 starts x Prescott, Haswell; no AVX-512)
    "cartpole_nvc_rk4": Case(_cartpole("nvc", 8.0), True, (1.135, 2.02)),
    "cartpole_nvc_mujoco": Case(_cartpole("nvc", 8.0, plant="mujoco"), True, (1.135, 2.025)),
    "cartpole_nvc_from_2.6": Case(_cartpole("nvc", 8.0, theta0=2.6), True, (1.235, 1.43)),
    "cartpole_nvc_noise_delay": Case(_cartpole("nvc", 12.0, noise=NOISE, delay=1), True, (1.87, 5.95)),
    # iLQR, the same problem
    "cartpole_ilqr_rk4": Case(_cartpole("ilqr", 8.0), True, (1.14, 1.82)),
    "cartpole_ilqr_from_2.6": Case(_cartpole("ilqr", 8.0, theta0=2.6), True, (1.6, 1.6)),
    # Table II (open rollout, T = 2.2 s) on its own model: NVC inverts, SAC does not
    "cartpole_nvc_paper": Case(_cartpole("nvc", 20.0, paper=True, plant="model"), True, (3.045, 12.16)),
    "cartpole_nvc_paper_from_2.6": Case(_cartpole("nvc", 15.0, paper=True, plant="model", theta0=2.6), True,
                                        (3.225, 7.045)),
    "cartpole_sac_paper_from_2.6": Case(_cartpole("sac", 15.0, paper=True, plant="model", theta0=2.6), False),
    # the biped from standing at rest (BipedParams(): Table II, three iterations per control step), 6 s
    "biped_hybrid": Case(_biped(6.0), True, (7, 7), "steps"),
    # a UR5 to a posture (reach_problem's defaults), RK4 plant
    "reach_ur5": Case(_reach(4.0), True, (1.71, 1.71)),
}

#: measured, and left out because the outcome itself depends on rounding (the notes' 48 runs):
#: the robust NVC under a 5 N limit inverted in 2.4-9.5 s in 47 runs and not within 15 s in one
#: (Prescott), and in 2.4-8.0 s in all 32 runs of the compiled first step; the biped on MuJoCo (6 s from standing at rest) fell in 2 of 32 runs, one under each of Prescott
#: and Haswell (AMD EPYC without AVX-512)
LEFT_OUT = {
    "cartpole_nvc_5N": Case(_cartpole("nvc", 15.0, u_max=5.0), True, (2.365, 9.475)),
    "biped_mujoco": Case(_biped(6.0, plant="mujoco"), True, (5, 8), "steps"),
}


def _nudges(count: int, seed: int) -> list[np.ndarray | None]:
    """The measured starts: none, then random velocity changes of 1e-15 to 1e-10."""
    rng = np.random.default_rng(seed)
    return [None] + [rng.normal(size=12) * 10.0 ** rng.uniform(-15, -10) for _ in range(count - 1)]


@pytest.mark.parametrize("name", list(CASES))
def test_closed_loop_outcome(name):
    case = CASES[name]
    if "mujoco" in name:
        pytest.importorskip("mujoco")
    got = case.run(None)
    assert got.success == case.success, f"{name}: {got}, expected success={case.success}"
    if case.measured is None:
        return
    lo, hi = case.window()
    value = got.time if case.kind == "time" else got.steps
    assert lo <= value <= hi, f"{name}: {case.kind} {value}, outside [{lo:.3f}, {hi:.3f}] (measured {case.measured})"


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    every = {**CASES, **LEFT_OUT}
    for name in sys.argv[1:] or list(every):
        outcomes = [every[name].run(dv) for dv in _nudges(16, seed=7)]
        values = [o.time if every[name].kind == "time" else o.steps for o in outcomes if o.success]
        print(f"{name}: {sum(o.success for o in outcomes)}/16 succeed, range "
              f"{(min(values), max(values)) if values else None}", flush=True)
