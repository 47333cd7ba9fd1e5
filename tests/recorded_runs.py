"""The short closed loops that tests/test_same_numbers.py records, and checkpoints of them.

:data:`RUNS` names one closed loop of every kind the figures use: the cart-pole's robust and
Table II NVC, the Python reference loop, the baselines, noise and delay, MuJoCo; the biped on the
hybrid plant, with a torso kick, from a predicted start and on MuJoCo; a UR5 reach. Each builds a
fresh :class:`Setup`: the object that the loop calls, the receding-horizon controller inside it
(whose :meth:`~nvc_pin.control.base.RecedingHorizonController.snapshot` is the loop state) and a
function that runs the loop with a given controller in its place.

A :class:`Checkpoint` is one control step of a run: the time, the state the controller measured and
its loop state before the step. :func:`evaluate` replays that step on any machine: ``J`` and
``dJ/dU`` of the default plan (the shifted plan, on the open rollout, and on NVC's feedback rollout
when it has one) and one control update (the applied control, the new plan, the update's ``J`` and
its decisions).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nvc_pin.control.base import RecedingHorizonController


@dataclass
class Setup:
    """One closed loop ready to run.

    Attributes:
        controller: what the loop calls (``u = controller(t, y)``, with ``problem``, ``dt``,
            ``name`` and ``last_info``).
        memory: the receding-horizon controller whose loop state a checkpoint holds.
        run: ``run(controller)`` runs the loop with ``controller`` in place of :attr:`controller`
            and returns its arrays (``states``, ``controls``, ...).
    """

    controller: object
    memory: RecedingHorizonController
    run: Callable[[object], dict]


def _cartpole(name: str, seconds: float, plant: str = "rk4", paper: bool = False, noise=None, delay: int = 0,
              compiled: bool = True, theta0: float = np.pi, **overrides) -> Setup:
    from nvc_pin.sim.closed_loop import simulate
    from nvc_pin.sim.plants import make_plant
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_controller, initial_state

    p = CartPoleParams.paper() if paper else CartPoleParams()
    if not compiled:
        overrides["backend"] = "python"
    ctl = cartpole_controller(name, p, **overrides)
    robot = ctl.problem.robot
    built = make_plant(plant, robot, ctl.dt)

    def run(controller) -> dict:
        res = simulate(controller, initial_state(robot, theta0), seconds, plant=built, noise=noise, noise_seed=3,
                       delay=delay)
        return {"states": res.states, "controls": res.controls, "costs": res.costs}

    return Setup(ctl, ctl, run)


def _biped(seconds: float, **params) -> Setup:
    from nvc_pin.control import NVCSettings
    from nvc_pin.experiments.biped.loop import StartingController
    from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, torso_kicks
    from nvc_pin.sim.closed_loop import simulate
    from nvc_pin.systems.biped import model as biped

    kick = params.pop("torso_kick", None)
    every = params.pop("every", None)
    params.setdefault("nvc", NVCSettings.biped(iterations=1))  # the paper's one iteration per control step
    loop = BipedLoop(BipedParams(**params))

    def run(controller) -> dict:
        disturbance = torso_kicks(kick, every) if kick else None

        def ends(t, x):
            return loop.fall_reason(x)

        res = simulate(controller, biped.standing_state(), seconds, plant=loop.plant, stop=ends,
                       disturbance=disturbance)
        return {"states": res.states, "controls": res.controls, "contact_forces": res.contact_forces}

    return Setup(StartingController(loop), loop.controller, run)


def _reach(seconds: float) -> Setup:
    from nvc_pin.model.robot import Robot
    from nvc_pin.sim.closed_loop import simulate
    from nvc_pin.sim.plants import PlantSpec
    from nvc_pin.systems.reach.problem import reach_problem

    robot = Robot.from_example_robot_data("ur5", load_visuals=False)
    reach = reach_problem(robot, [0.3, -1.2, 1.0, -0.5, 0.8, 0.2])
    spec = PlantSpec(kind="rk4")
    built = spec.build(robot, reach.problem.dt)
    ctl = reach.controller()

    def run(controller) -> dict:
        res = simulate(controller, reach.x_start, seconds, plant=built, **spec.sim_options())
        return {"states": res.states, "controls": res.controls}

    return Setup(ctl, ctl, run)


#: name -> a fresh :class:`Setup` of that run (short: all of them run in about a minute)
RUNS: dict[str, Callable[[], Setup]] = {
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
    "cartpole_nvc_from_2.6": lambda: _cartpole("nvc", 1.0, theta0=2.6),
    "cartpole_nvc_paper_from_2.6": lambda: _cartpole("nvc", 0.5, paper=True, theta0=2.6),
    "cartpole_ilqr_from_2.6": lambda: _cartpole("ilqr", 0.5, theta0=2.6),
    "cartpole_sac_from_2.6": lambda: _cartpole("sac", 0.3, paper=True, theta0=2.6),
    "cartpole_gd_from_2.6": lambda: _cartpole("gd", 0.2, paper=True, theta0=2.6),
    "cartpole_cg_from_2.6": lambda: _cartpole("cg", 0.2, paper=True, theta0=2.6),
    "biped": lambda: _biped(2.5),
    "biped_kick": lambda: _biped(1.5, torso_kick=-0.15, every=0.5, horizon=0.7),
    "biped_start": lambda: _biped(1.0, startup="predict", backward_steps=True, startup_predict=1.0,
                                  startup_touchdowns=1),
    "biped_mujoco": lambda: _biped(1.0, plant="mujoco"),
    "reach_ur5": lambda: _reach(0.3),
}

#: the runs that need MuJoCo to run (their checkpoints do not: the controller's model is Pinocchio's)
NEEDS_MUJOCO = ("cartpole_nvc_mujoco", "biped_mujoco")


# ------------------------------------------------------------------ checkpoints
@dataclass
class Checkpoint:
    """One control step of a run: ``step`` (index), ``t`` [s], ``y`` the state the controller
    measured, ``state`` its loop state before the step (a snapshot)."""

    step: int
    t: float
    y: np.ndarray
    state: dict


class Recorder:
    """The loop's controller, taking a :class:`Checkpoint` before each step in ``steps``
    (all steps when ``None``)."""

    def __init__(self, setup: Setup, steps=None):
        self.setup = setup
        self.steps = None if steps is None else set(steps)
        self.checkpoints: list[Checkpoint] = []
        self._count = 0

    @property
    def problem(self):
        return self.setup.controller.problem

    @property
    def dt(self) -> float:
        return self.setup.controller.dt

    @property
    def name(self) -> str:
        return self.setup.controller.name

    @property
    def last_info(self):
        return self.setup.controller.last_info

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        if self.steps is None or self._count in self.steps:
            self.checkpoints.append(Checkpoint(self._count, float(t), np.array(y, float), self.setup.memory.snapshot()))
        self._count += 1
        return self.setup.controller(t, y)


#: the float results of :func:`evaluate` (arrays compared relative to their largest entry)
NUMBERS = ("J_open", "dJdU_open", "J_feedback", "dJdV_feedback", "u", "plan", "J_default", "J")
#: the decisions of the update (compared exactly)
DECISIONS = ("status", "accepted", "backtracks", "iterations")


def evaluate(setup: Setup, cp: Checkpoint, y: np.ndarray | None = None) -> dict:
    """Replay the control step of ``cp`` on ``setup`` (from the state ``y`` instead of ``cp.y``
    when given): the numbers of :data:`NUMBERS` and the decisions of :data:`DECISIONS`."""
    y = cp.y if y is None else y
    memory = setup.memory
    problem = memory.problem
    memory.restore(cp.state)
    if memory.started:
        memory.shift()  # the default plan of this step
    V = memory.plan.copy()
    out: dict = {}
    out["J_open"], out["dJdU_open"] = problem.value_and_gradient(y, V)
    feedback = getattr(memory, "feedback", None)
    if feedback is not None:
        sol, _ = feedback.adjoint(y, V)
        out["J_feedback"], out["dJdV_feedback"] = sol.J, sol.gradient
    memory.restore(cp.state)
    out["u"] = np.asarray(setup.controller(cp.t, y), float)
    out["plan"] = memory.plan.copy()
    info = memory.last_info
    out["J_default"], out["J"] = info.J_default, info.J
    out.update(status=str(info.status), accepted=bool(info.accepted), backtracks=int(info.backtracks),
               iterations=int(info.iterations))
    return out


def gap(a: dict, b: dict) -> float:
    """The largest difference of the numbers of two :func:`evaluate` results, each relative to the
    largest entry of that number in ``b`` (at least 1e-300); ``inf`` when a decision differs."""
    if any(a[k] != b[k] for k in DECISIONS):
        return float("inf")
    worst = 0.0
    for key in NUMBERS:
        if key not in b:
            continue
        x, y = np.asarray(a[key], float), np.asarray(b[key], float)
        if x.shape != y.shape:
            return float("inf")
        scale = max(float(np.abs(y).max(initial=0.0)), 1e-300)
        worst = max(worst, float(np.abs(x - y).max(initial=0.0)) / scale)
    return worst


def nudged_states(setup: Setup, y: np.ndarray, count: int, size: float, seed: int) -> list[np.ndarray]:
    """``count`` states ``y (+) d`` with ``d`` random tangent vectors, each entry ``size`` times the
    largest entry of ``y`` (at least 1) in magnitude (the stand-in for another machine's rounding)."""
    manifold = setup.memory.problem.cost_model.manifold
    rng = np.random.default_rng(seed)
    scale = size * max(1.0, float(np.abs(y).max()))
    ndx = setup.memory.problem.robot.ndx
    return [manifold.integrate(y, scale * rng.choice([-1.0, 1.0], ndx) * rng.uniform(0.5, 1.0, ndx))
            for _ in range(count)]
