"""The generated step (nvc_pin.backends.generated): the same numbers as Pinocchio's algorithms to
rounding, its Jacobians and vector-Jacobian products against central finite differences on the
manifold (pin.integrate perturbations), several robots and states, fixed seeds; and its use by
NVC's compiled update, by iLQR's forward pass and by the plant."""

from __future__ import annotations

import os

import numpy as np
import pytest

from nvc_pin.backends import native
from nvc_pin.backends.generated import _check_temporaries, generated_step, status
from nvc_pin.control.baselines.ilqr import ILQR
from nvc_pin.dynamics.discretization import SemiImplicitEuler, make_discretization
from nvc_pin.exceptions import InvalidParameter, NativeUnavailable
from nvc_pin.model.manifold import StateManifold
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem
from nvc_pin.systems.biped.model import make_robot as make_biped
from tests.conftest import load_robot, require_native

H = 1e-6
FLAT_ROBOTS = ["cartpole", "double_pendulum", "ur5", "biped3link"]


@pytest.fixture(autouse=True, scope="module")
def _needs_native():
    """Every test here runs the generated step: the Euler sweeps and the code generator."""
    require_native("euler_sweeps", "codegen")


def flat_robot(name):
    return make_biped() if name == "biped3link" else load_robot(name)


def pair(robot, dt=0.01):
    """(generated, Pinocchio) discretizations of the same robot."""
    gen = SemiImplicitEuler(robot, dt, generated=True)
    assert gen.uses_generated, status(robot.model)
    return gen, SemiImplicitEuler(robot, dt, generated=False)


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(1.0, np.abs(b).max())


def _controls(robot, rng, N, scale=0.3):
    span = np.minimum(robot.u_max, 5.0)
    return scale * span * rng.uniform(-1, 1, size=(N, robot.nu))


@pytest.mark.parametrize("name", FLAT_ROBOTS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_and_sweep_equal_pinocchio(name, seed):
    robot = flat_robot(name)
    rng = np.random.default_rng(seed)
    S = StateManifold(robot)
    gen, ref = pair(robot)
    x0 = S.random_state(rng, 0.5)
    U = _controls(robot, rng, 30)
    assert rel(gen.step(x0, U[0]), ref.step(x0, U[0])) < 1e-12
    X = gen.rollout(x0, U).copy()
    assert rel(X, ref.rollout(x0, U)) < 1e-10
    Xj, Fx, Fu = (a.copy() for a in gen.rollout_jacobians(x0, U))
    assert np.array_equal(Xj, X)  # the sweep's states are the rollout's, bit for bit
    Xr, Fxr, Fur = ref.rollout_jacobians(x0, U)
    assert rel(Fx, Fxr) < 1e-9
    assert rel(Fu, Fur) < 1e-9


@pytest.mark.parametrize("name", FLAT_ROBOTS)
@pytest.mark.parametrize("seed", [0, 1])
def test_jacobians_match_finite_differences(name, seed):
    robot = flat_robot(name)
    rng = np.random.default_rng(10 + seed)
    S = StateManifold(robot)
    gen, _ = pair(robot)
    x = S.random_state(rng, 0.5)
    u = _controls(robot, rng, 1)
    _, Fx, Fu = gen.rollout_jacobians(x, u)
    xn = gen.step(x, u[0])

    def minus(y):  # y (-) xn; atan2 on SO(2): pin.difference returns 0 for angles ~1e-10 between
        return S.difference_batch(xn, y[None])[0]  # configurations off unit norm by 1e-16 (docs/PITFALLS.md)

    FDx = np.array([(minus(gen.step(S.integrate(x, H * e), u[0])) - minus(gen.step(S.integrate(x, -H * e), u[0])))
                    / (2 * H) for e in np.eye(robot.ndx)]).T
    FDu = np.array([(minus(gen.step(x, u[0] + H * e)) - minus(gen.step(x, u[0] - H * e))) / (2 * H)
                    for e in np.eye(robot.nu)]).T
    assert rel(Fx[0], FDx) < 1e-7
    assert rel(Fu[0], FDu) < 1e-7


def _problem(robot, disc, N=20):
    nv = robot.nv
    cost = QuadraticCost(robot, Q=np.diag(np.r_[np.full(nv, 3.0), np.full(nv, 0.2)]), P=np.eye(2 * nv),
                         x_goal=robot.neutral_state())
    return ControlProblem(robot, cost, horizon=N * disc.dt, dt=disc.dt, discretization=disc)


@pytest.mark.parametrize("name", FLAT_ROBOTS)
def test_vjp_update_equals_jacobian_update(name):
    """NVC's compiled update by vector-Jacobian products equals the one from the Jacobians."""
    robot = flat_robot(name)
    rng = np.random.default_rng(5)
    S = StateManifold(robot)
    gen, ref = pair(robot)
    pg, pr = _problem(robot, gen), _problem(robot, ref)
    assert pg.adjoint_by_vjp and not pr.adjoint_by_vjp
    x0 = S.random_state(rng, 0.3)
    U = _controls(robot, rng, pg.N)
    nu = robot.nu
    args = (np.eye(nu), 5.0, -np.ones(nu), np.ones(nu))
    Jg, p_g, w_g, pred_g = pg.evaluate_nvc_update(x0, U, *args)
    rho_g = pg.costates.rho.copy()
    Jr, p_r, w_r, pred_r = pr.evaluate_nvc_update(x0, U, *args)
    assert Jg == pytest.approx(Jr, rel=1e-10)
    assert rel(p_g, p_r) < 1e-9 and rel(w_g, w_r) < 1e-9
    assert pred_g == pytest.approx(pred_r, rel=1e-8)
    assert rel(rho_g, pr.costates.rho) < 1e-9


@pytest.mark.parametrize("name", ["cartpole", "ur5"])
def test_vjp_gradient_and_costates_match_finite_differences(name):
    """p dt = dJ/dU and rho[0] = dJ/dx0 from the generated reverse sweeps, against central
    differences of the cost (controls, and tangent perturbations of x0)."""
    robot = flat_robot(name)
    rng = np.random.default_rng(7)
    S = StateManifold(robot)
    gen, _ = pair(robot)
    problem = _problem(robot, gen, N=12)
    assert problem.adjoint_by_vjp  # the costates come from the generated reverse sweeps
    x0 = S.random_state(rng, 0.3)
    U = _controls(robot, rng, problem.N)
    nu = robot.nu
    J, p, _, _ = problem.evaluate_nvc_update(x0, U, np.eye(nu), 1.0, -np.full(nu, 1e9), np.full(nu, 1e9))
    rho0 = problem.costates.rho[0].copy()
    assert J == pytest.approx(problem.cost(x0, U), rel=1e-12)
    FD = np.zeros_like(U)
    for k in range(problem.N):
        for i in range(nu):
            Up, Um = U.copy(), U.copy()
            Up[k, i] += H
            Um[k, i] -= H
            FD[k, i] = (problem.cost(x0, Up) - problem.cost(x0, Um)) / (2 * H)
    assert np.abs(p * problem.dt - FD).max() / np.abs(FD).max() < 1e-5
    fd = np.array([(problem.cost(S.integrate(x0, H * e), U) - problem.cost(S.integrate(x0, -H * e), U)) / (2 * H)
                   for e in np.eye(robot.ndx)])
    assert np.abs(rho0 - fd).max() / np.abs(fd).max() < 1e-5


def test_ilqr_forward_pass_uses_the_generated_step():
    """The compiled forward pass steps with the generated code: with zero gains its states are
    the generated rollout's, bit for bit; an iLQR update matches the Pinocchio one to rounding."""
    robot = flat_robot("cartpole")
    gen, ref = pair(robot)
    rng = np.random.default_rng(3)
    x0 = StateManifold(robot).random_state(rng, 0.3)
    results = []
    for disc in (gen, ref):
        problem = _problem(robot, disc, N=40)
        ctrl = ILQR(problem, max_iterations=1, u_min=robot.u_min, u_max=robot.u_max)
        if disc is gen:
            assert ctrl.uses_native, native.status("ilqr_passes")  # the compiled forward pass is what is tested
            U = _controls(robot, rng, problem.N)
            X = disc.rollout(x0, U).copy()
            from nvc_pin.control.baselines.riccati import BackwardPass

            N, n = problem.N, robot.ndx
            bp = BackwardPass(k=np.zeros_like(U), K=np.zeros((N, robot.nu, n)), Vx=np.zeros((N + 1, n)),
                              Vxx=np.zeros((N + 1, n, n)), Qu=np.zeros_like(U), dV=(0.0, 0.0))
            Un, J = ctrl.forward_pass(x0, U, X, bp, 1.0)
            assert np.array_equal(Un, U)
            assert J == problem.cost(x0, U)
        U_new, info = ctrl.improve(x0, np.zeros((problem.N, robot.nu)))
        results.append((U_new, info.J))
    assert rel(results[0][0], results[1][0]) < 1e-7
    assert results[0][1] == pytest.approx(results[1][1], rel=1e-9)


def test_models_without_a_generated_step_keep_pinocchio():
    solo = load_robot("solo12")  # a free-flyer base: not a flat manifold
    D = SemiImplicitEuler(solo, 0.01, generated="auto")
    assert not D.uses_generated
    assert "flat" in status()
    with pytest.raises(NativeUnavailable, match="solo"):
        SemiImplicitEuler(solo, 0.01, generated=True)
    with pytest.raises(InvalidParameter, match="generated"):
        SemiImplicitEuler(flat_robot("cartpole"), 0.01, generated="yes")
    with pytest.raises(InvalidParameter, match="rk4"):
        make_discretization(flat_robot("cartpole"), 0.01, "rk4", generated=True)
    assert generated_step(solo.model, solo.is_flat) is None


def test_environment_switch_and_explicit_off(monkeypatch):
    robot = flat_robot("cartpole")
    assert not SemiImplicitEuler(robot, 0.01).uses_generated  # opt-in: a model's first use compiles C
    assert SemiImplicitEuler(robot, 0.01, generated="auto").uses_generated
    assert not SemiImplicitEuler(robot, 0.01, backend="python", generated="auto").uses_generated
    monkeypatch.setenv("NVC_PIN_GENERATED", "0")
    assert not SemiImplicitEuler(robot, 0.01, generated="auto").uses_generated
    assert SemiImplicitEuler(robot, 0.01, generated=True).uses_generated  # explicit beats the switch


def test_generated_source_guard():
    _check_temporaries("/* */\nvoid f(const double* x, double* y) {\n   double v[2];\n   v[1] = x[0];\n}\n")
    with pytest.raises(RuntimeError, match="temporaries"):
        _check_temporaries("/* */\nvoid f(const double* x, double* y) {\n   double v[2];\n   v[2] = x[0];\n}\n")


def test_cartpole_problem_runs_on_the_generated_step():
    from nvc_pin.systems.cartpole import CartPoleParams, cartpole_nvc

    ctl = cartpole_nvc(CartPoleParams.paper())
    assert ctl.problem.discretization.uses_generated and ctl.problem.adjoint_by_vjp
    assert not cartpole_nvc(CartPoleParams.paper(generated=False)).problem.adjoint_by_vjp
    assert cartpole_nvc().problem.discretization.uses_generated  # the robust default too


def test_jacobian_compiled_on_first_sweep_and_its_failure_falls_back(monkeypatch):
    import nvc_pin.backends.generated as generated

    robot = flat_robot("double_pendulum")
    gen, ref = pair(robot)
    rng = np.random.default_rng(1)
    x0 = StateManifold(robot).random_state(rng, 0.3)
    U = _controls(robot, rng, 5)
    monkeypatch.setattr(generated.GeneratedStep, "jac", property(lambda self: (_ for _ in ()).throw(OSError("no cc"))))
    with pytest.warns(RuntimeWarning, match="no cc"):
        X, Fx, Fu = (a.copy() for a in gen.rollout_jacobians(x0, U))
    assert np.array_equal(X, gen.rollout(x0, U))  # the states still come from the generated step
    Xr, Fxr, Fur = ref.rollout_jacobians(x0, U)
    assert rel(Fx, Fxr) < 1e-9 and rel(Fu, Fur) < 1e-9  # Pinocchio's derivatives at those states
    assert gen.uses_generated  # the step and NVC's vector-Jacobian products stay generated


def test_large_generated_jacobian_is_not_compiled():
    """ur5's generated Jacobian (about 700 KB of C) would be slower than Pinocchio's analytic
    derivatives: the sweep takes those, at the generated step's states."""
    robot = flat_robot("ur5")
    gen, ref = pair(robot)
    assert gen.generated.jac is None and "exceeds" in gen.generated.jacobian_note
    rng = np.random.default_rng(2)
    x0 = StateManifold(robot).random_state(rng, 0.3)
    U = _controls(robot, rng, 6)
    X, Fx, Fu = (a.copy() for a in gen.rollout_jacobians(x0, U))
    assert np.array_equal(X, gen.rollout(x0, U))
    Xr, Fxr, Fur = ref.rollout_jacobians(x0, U)
    assert rel(Fx, Fxr) < 1e-9 and rel(Fu, Fur) < 1e-9


def test_a_models_step_compiles_in_the_foreground_as_a_child(monkeypatch, tmp_path):
    """The C compiler of a model's generated step runs through ``children.run`` (a child of this
    process, killed on interrupt), and a failed compile leaves no half-written library."""
    import nvc_pin.backends.generated as generated
    from nvc_pin.backends.native import children

    robot = flat_robot("cartpole")
    generator = native.load("codegen")
    monkeypatch.setenv("NVC_PIN_CACHE", str(tmp_path))
    jobs = []
    run = children.run
    monkeypatch.setattr(children, "run", lambda work, *a, **k: run(jobs.extend(work) or work, *a, **k))
    path = generated._compiled(generator, robot.model, "testkey", "step")
    assert path == str(tmp_path / "step_testkey.so") and len(jobs) == 1
    assert jobs[0].cmd[0] == (os.environ.get("CC") or "cc") and jobs[0].target == path
    monkeypatch.setenv("CC", "false")  # a compiler that fails
    with pytest.raises(RuntimeError):
        generated._compiled(generator, robot.model, "otherkey", "step")
    assert not [f for f in os.listdir(tmp_path) if f.startswith("step_otherkey") and f.endswith((".so", ".tmp"))]
