"""The two twins of the closed-loop rollout and of NVC's update, compared pair by pair on several
problems: the Python twin (``backend="python"``: the rollout stepped in Python, the costates from
the step Jacobians, the numpy cost) against the compiled one (the compiled cost ``trajectory_cost``,
the compiled closed-loop rollout and costates, and the whole update in one call).

Each case is a problem and a measured state. For every case the same checks run: the cost and its
gradients, the rollout, the sensitivity ``p = (dJ/dv) / dt`` and the update's decisions. The
arms' cases start with a joint past the limit wall, so the wall's terms are exercised.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import require_native, twin_plan_tolerance

from nvc_pin import Robot
from nvc_pin.control import NVC, NVCSettings
from nvc_pin.control.feedback_rollout import FeedbackRollout
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.sim.plants import ModelPlant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_problem, initial_state
from nvc_pin.systems.reach import offset_goal, reach_problem, start_posture


@dataclass
class Case:
    """A problem, the NVC settings and limits its controllers take, the state to start from and the
    controller of a backend (the arms': ``reach.controller``, with the terminal policy)."""

    problem: ControlProblem
    settings: NVCSettings
    u_min: np.ndarray
    u_max: np.ndarray
    x0: np.ndarray
    controller: Callable[[str], NVC]


def _cartpole(u_ref: float | None) -> Case:
    p = CartPoleParams()
    problem = cartpole_problem(p)
    if u_ref is not None:
        c = problem.cost_model
        cost = QuadraticCost(problem.robot, c.Q, c.x_goal, P=c.P, R_u=c.R_u, u_ref=[u_ref])
        problem = ControlProblem(problem.robot, cost, problem.horizon, problem.dt, discretization=problem.discretization)
    lo, hi = np.full(1, -p.u_max), np.full(1, p.u_max)
    return Case(problem, p.nvc, lo, hi, initial_state(problem.robot, 2.5),
                lambda backend: NVC(problem, p.nvc, u_min=lo, u_max=hi, backend=backend))


def _arm(name: str) -> Case:
    robot = Robot.from_example_robot_data(name, load_visuals=False)
    q0 = start_posture(robot)
    reach = reach_problem(robot, offset_goal(robot, q0), q0)
    x0 = reach.x_start.copy()
    wall = reach.problem.cost_model.wall
    upper = robot.model.upperPositionLimit[wall.idx_q[0]]
    x0[wall.idx_q[0]] = 0.5 * (wall.upper[0] + upper)  # past the first joint's wall, inside its limit
    u_max = np.asarray(reach.settings.u_max, float)
    return Case(reach.problem, reach.settings.nvc, -u_max, u_max, x0, lambda backend: reach.controller(backend=backend))


CASES = {"cartpole": lambda: _cartpole(None), "cartpole_u_ref": lambda: _cartpole(3.0), "ur5": lambda: _arm("ur5"),
         "panda": lambda: _arm("panda")}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request) -> Case:
    require_native("euler_sweeps", "codegen", "ilqr_passes")
    c = CASES[request.param]()
    if c.problem.discretization.generated is None:
        pytest.skip("no generated step for this model (CppADCodeGen)")
    return c


def _twins(case: Case) -> tuple[FeedbackRollout, FeedbackRollout]:
    """The Python and the compiled rollout, primed on one shared nominal and its gains (one update of
    the Python twin's from the plan of a first clipped open rollout)."""
    p = case.problem
    py = FeedbackRollout(p, case.u_min, case.u_max, case.settings.feedback_weight, backend="python")
    cc = FeedbackRollout(p, case.u_min, case.u_max, case.settings.feedback_weight, backend="compiled")
    rng = np.random.default_rng(3)
    V = np.clip(rng.normal(0.0, 0.5, (p.N, p.robot.nu)) * case.u_max, case.u_min, case.u_max)
    first = py.cost(case.x0, V)
    py.update(first.X, first.U)
    cc.restore(py.snapshot())
    return py, cc


def _plan(case: Case) -> np.ndarray:
    """A plan with some inputs at the limits: the clipped and the free inputs both occur."""
    rng = np.random.default_rng(11)
    return rng.normal(0.0, 0.7, (case.problem.N, case.problem.robot.nu)) * case.u_max


def test_the_cost_twins_agree(case):
    """J, dJ/dx and dJ/du of the numpy cost and of the compiled trajectory cost (every term: state,
    control and wall), on a closed-loop trajectory."""
    from nvc_pin.backends import native

    py, _ = _twins(case)
    p = case.problem
    traj = py.cost(case.x0, _plan(case))
    cost = p.cost_model
    ref = QuadraticCost(p.robot, cost.Q, cost.x_goal, P=cost.P, R_u=cost.R_u, u_ref=cost.u_ref, wall=cost.wall,
                        backend="python")
    J, Gx, Gu = ref.total_and_gradients(traj.X, traj.U, p.dt)
    if cost.wall is not None:
        assert cost.wall.crossed(traj.X)  # the wall's terms are part of the comparison
    G, GuC = np.empty_like(Gx), np.empty_like(traj.U)
    Jc = native.load().trajectory_cost(p.robot.model, traj.X, traj.U, cost.native_cost_args(), p.dt, True, G, GuC)
    assert Jc == pytest.approx(J, rel=1e-12)
    np.testing.assert_allclose(G, Gx, rtol=1e-11, atol=1e-12 * np.abs(Gx).max())
    np.testing.assert_allclose(GuC, 0.0 if Gu is None else Gu, rtol=1e-11, atol=1e-12 * (1 + np.abs(GuC).max()))
    assert cost.total(traj.X, traj.U, p.dt) == pytest.approx(J, rel=1e-12)


def test_the_rollout_twins_agree(case):
    """The closed-loop states, applied controls and clipping masks of both twins."""
    py, cc = _twins(case)
    V = _plan(case)
    a, b = py.cost(case.x0, V), cc.cost(case.x0, V)
    assert 0 < a.S.sum() < a.S.size  # some inputs clipped, some free
    np.testing.assert_array_equal(a.S, b.S)
    np.testing.assert_allclose(b.X, a.X, rtol=0, atol=1e-10 * (1 + np.abs(a.X).max()))
    np.testing.assert_allclose(b.U, a.U, rtol=0, atol=1e-10 * (1 + np.abs(a.U).max()))
    assert b.J == pytest.approx(a.J, rel=1e-10)


def test_the_sensitivity_twins_agree(case):
    """J and p = (dJ/dv) / dt: the Python twin's costates from the step Jacobians, the compiled
    twin's from the generated step's vector-Jacobian products."""
    py, cc = _twins(case)
    V = _plan(case)
    a, b = py.sensitivity(case.x0, V), cc.sensitivity(case.x0, V)
    assert np.isfinite(a.J) and np.abs(a.p).max() > 0
    assert b.J == pytest.approx(a.J, rel=1e-10)
    np.testing.assert_allclose(b.p, a.p, rtol=0, atol=1e-8 * np.abs(a.p).max())


def test_the_update_twins_take_the_same_decisions(case):
    """NVC's Python loop on the Python twin and the compiled update, re-synchronised after every
    control step of a closed loop on an RK4 plant: the same iterations, backtracks, evaluations and
    status, and plans equal to rounding."""
    p = case.problem
    fast, slow = case.controller("compiled"), case.controller("python")
    plant = ModelPlant(p.robot, p.dt, "rk4", 5)
    x, evaluations = case.x0.copy(), 0
    for i in range(25):
        uf = fast(i * fast.dt, x)
        slow(i * slow.dt, x)
        a, b = fast.last_info, slow.last_info
        assert a.compiled and not b.compiled
        assert (a.iterations, a.backtracks, a.status, a.accepted, a.evaluations) == \
            (b.iterations, b.backtracks, b.status, b.accepted, b.evaluations), i
        assert a.J == pytest.approx(b.J, rel=1e-9)
        assert np.max(np.abs(fast.plan - slow.plan)) <= twin_plan_tolerance(slow, x)
        evaluations += a.evaluations
        slow.recall_loop_memory(fast.loop_memory())
        x = plant.step(x, uf)
    assert evaluations > 25  # line searches happened
