"""Property-based tests on random robots.

Random kinematic trees are written as URDF text (revolute, prismatic and continuous
joints with random axes and origins, branching, random physically valid masses and
inertias, a floating base sometimes), loaded through :meth:`Robot.from_urdf_string`, and
their discrete-dynamics Jacobians (the slow per-step reference and the fast horizon
sweep, Euler and RK4) and :meth:`ControlProblem.value_and_gradient` are checked against
central finite differences on the state manifold.

Ill-conditioned draws are excluded by construction, not by loose tolerances: masses in
[0.3, 3] kg, principal moments built from three positive "spreads" (so they are positive
and satisfy the triangle inequality with margin), links shorter than 0.5 m, moderate
velocities, ``dt = 0.01`` s.

Malformed URDF text (truncation, bad numbers, missing parents, cycles, duplicate names,
NaN masses, a non-robot root, binary garbage, ...) must raise an :class:`NvcError`; that
fuzz runs in a child interpreter so a crash inside Pinocchio fails the test instead of
killing pytest (``python tests/test_properties.py --fuzz-urdf N`` runs it by hand).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from nvc_pin.dynamics.discretization import make_discretization
from nvc_pin.exceptions import NvcError
from nvc_pin.model.manifold import StateManifold
from nvc_pin.model.robot import Robot
from nvc_pin.ocp.cost import QuadraticCost
from nvc_pin.ocp.problem import ControlProblem

#: Random robots per CI run, per property.
N_STEP_JAC = 150
N_ROLLOUT_JAC = 80
N_GRADIENT = 100
N_FUZZ = 540

DT = 0.01
#: Finite-difference step on the tangent space / on the controls.
H = 1e-6
#: Relative tolerance of a central difference with step 1e-6 on these well-conditioned draws
#: (truncation ~h^2, rounding ~1e-16/h; measured worst cases are ~1e-8).
RTOL = 1e-5


def _fd_settings(n: int):
    return settings(
        max_examples=n,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


# --------------------------------------------------------------------------- random trees
@dataclass
class JointSpec:
    name: str
    kind: str  # revolute | prismatic | continuous
    parent: int
    axis: tuple[float, float, float]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass
class LinkSpec:
    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: np.ndarray  # 3x3 symmetric positive definite, triangle inequality holds


@dataclass
class TreeSpec:
    links: list[LinkSpec]
    joints: list[JointSpec]
    floating: bool
    seed: int

    @property
    def n_joints(self) -> int:
        return len(self.joints)


def _rotation(r: float, p: float, y: float) -> np.ndarray:
    return pin.rpy.rpyToMatrix(r, p, y)


_angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
_coord = st.floats(-0.4, 0.4, allow_nan=False, allow_infinity=False)
_triple = st.tuples(_coord, _coord, _coord)
_rpy = st.tuples(_angle, _angle, _angle)
_ALIGNED = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)]


@st.composite
def axes(draw) -> tuple[float, float, float]:
    """A unit axis: axis-aligned (Pinocchio's RX/PY/... joints) or any direction (unaligned joints)."""
    if draw(st.booleans()):
        return draw(st.sampled_from(_ALIGNED))
    theta = draw(st.floats(0.0, math.pi))
    phi = draw(_angle)
    return (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))


@st.composite
def links(draw, name: str) -> LinkSpec:
    """A rigid body: mass [kg], centre of mass [m] and a rotated principal inertia [kg m^2]."""
    mass = draw(st.floats(0.3, 3.0))
    spreads = np.array([draw(st.floats(0.01, 0.1)) for _ in range(3)])  # sum_i m r_i^2-like terms
    principal = mass * np.array([spreads[1] + spreads[2], spreads[0] + spreads[2], spreads[0] + spreads[1]])
    R = _rotation(*draw(_rpy))
    inertia = R @ np.diag(principal) @ R.T
    return LinkSpec(name, mass, draw(st.tuples(*[st.floats(-0.2, 0.2)] * 3)), 0.5 * (inertia + inertia.T))


@st.composite
def trees(draw, max_joints: int = 5) -> TreeSpec:
    """A random kinematic tree of 1..max_joints moving joints (each joint's parent is any earlier link)."""
    n = draw(st.integers(1, max_joints))
    body = [draw(links(f"link{i}")) for i in range(n + 1)]
    joints = []
    for i in range(1, n + 1):
        joints.append(
            JointSpec(
                name=f"joint{i}",
                kind=draw(st.sampled_from(["revolute", "prismatic", "continuous"])),
                parent=draw(st.integers(0, i - 1)),
                axis=draw(axes()),
                xyz=draw(_triple),
                rpy=draw(_rpy),
            )
        )
    floating = draw(st.booleans()) and draw(st.booleans())  # about one in four
    return TreeSpec(body, joints, floating, draw(st.integers(0, 2**32 - 1)))


def _f(x: float) -> str:
    return repr(float(x))


def _v(t) -> str:
    return " ".join(_f(c) for c in t)


def to_urdf(spec: TreeSpec, name: str = "random_tree") -> str:
    """The URDF text of a tree."""
    out = [f'<?xml version="1.0"?>\n<robot name="{name}">']
    for link in spec.links:
        inr = link.inertia
        out.append(
            f'  <link name="{link.name}">\n'
            f"    <inertial>\n"
            f'      <origin xyz="{_v(link.com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(link.mass)}"/>\n'
            f'      <inertia ixx="{_f(inr[0, 0])}" ixy="{_f(inr[0, 1])}" ixz="{_f(inr[0, 2])}" '
            f'iyy="{_f(inr[1, 1])}" iyz="{_f(inr[1, 2])}" izz="{_f(inr[2, 2])}"/>\n'
            f"    </inertial>\n"
            f"  </link>"
        )
    for i, j in enumerate(spec.joints, start=1):
        limit = ""
        if j.kind in ("revolute", "prismatic"):
            limit = '\n    <limit lower="-3.0" upper="3.0" effort="50.0" velocity="10.0"/>'
        elif j.kind == "continuous":
            limit = '\n    <limit effort="50.0" velocity="10.0"/>'
        out.append(
            f'  <joint name="{j.name}" type="{j.kind}">\n'
            f'    <parent link="{spec.links[j.parent].name}"/>\n'
            f'    <child link="{spec.links[i].name}"/>\n'
            f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>\n'
            f'    <axis xyz="{_v(j.axis)}"/>{limit}\n'
            f"  </joint>"
        )
    out.append("</robot>\n")
    return "\n".join(out)


def load(spec: TreeSpec) -> Robot:
    """The robot of a tree; every joint but the floating base is actuated, without limits."""
    return Robot.from_urdf_string(to_urdf(spec), floating_base=spec.floating, u_min=-np.inf, u_max=np.inf)


def check_loaded(robot: Robot, spec: TreeSpec) -> None:
    """The model has the joints the text describes."""
    n = spec.n_joints
    assert robot.model.njoints == 1 + n + (1 if spec.floating else 0)
    n_cont = sum(j.kind == "continuous" for j in spec.joints)
    assert robot.nv == n + (6 if spec.floating else 0)
    assert robot.nq == n + n_cont + (7 if spec.floating else 0)
    assert robot.nu == n
    assert robot.is_flat == (not spec.floating)
    names = [j.name for j in spec.joints]
    assert sorted(nm for nm in robot.joint_names if nm in names) == sorted(names)  # depth-first order


def sample(robot: Robot, seed: int):
    """A random state (velocities ~ N(0, 1)) and control (~ N(0, 2)) from a fixed seed."""
    rng = np.random.default_rng(seed)
    x = StateManifold(robot).random_state(rng, velocity_scale=1.0)
    u = 2.0 * rng.normal(size=robot.nu)
    return x, u, rng


# --------------------------------------------------------------------------- FD helpers
class FDManifold(StateManifold):
    """The state manifold with an exact ``(-)`` on SO(2) (continuous) joints.

    Pinocchio 4.1's ``pin.difference`` on a continuous joint returns exactly 0 for a
    rotation of ~1e-10 rad in ~1.6% of configurations (RUBZ and unaligned alike, measured
    on 2000 random angles), which swamps a central difference of step 1e-6; ``atan2`` of
    the relative rotation is exact to rounding (the core's flat-model path uses it too).
    """

    def difference(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        d = super().difference(x0, x1)
        if self._so2_q.size:
            c0, s0 = x0[self._so2_q], x0[self._so2_q + 1]
            c1, s1 = x1[self._so2_q], x1[self._so2_q + 1]
            d[self._so2_v] = np.arctan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
        return d


def fd_state_jacobian(fun, manifold: StateManifold, x: np.ndarray, h: float = H) -> np.ndarray:
    """Central difference of a state-valued ``fun`` on the manifold: columns
    ``(fun(x (+) h e_i) (-) fun(x (+) -h e_i)) / 2h`` expressed at ``fun(x)``."""
    y0 = fun(x)
    n = 2 * manifold.nv
    J = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        yp, ym = fun(manifold.integrate(x, e)), fun(manifold.integrate(x, -e))
        J[:, i] = (manifold.difference(y0, yp) - manifold.difference(y0, ym)) / (2 * h)
    return J


def fd_control_jacobian(fun, manifold: StateManifold, u: np.ndarray, h: float = H) -> np.ndarray:
    """Central difference of a state-valued ``fun(u)`` (controls live in a vector space)."""
    y0 = fun(u)
    J = np.empty((2 * manifold.nv, u.size))
    for i in range(u.size):
        e = np.zeros(u.size)
        e[i] = h
        J[:, i] = (manifold.difference(y0, fun(u + e)) - manifold.difference(y0, fun(u - e))) / (2 * h)
    return J


def assert_close(actual: np.ndarray, expected: np.ndarray, what: str, rtol: float = RTOL, atol: float = 1e-9):
    """``|actual - expected|_max <= rtol |expected|_max + atol`` with a readable failure."""
    err = float(np.abs(actual - expected).max(initial=0.0))
    scale = float(np.abs(expected).max(initial=0.0))
    assert err <= rtol * scale + atol, f"{what}: max error {err:.3g} vs scale {scale:.3g} (rtol {rtol:g})"


# --------------------------------------------------------------------------- properties
@_fd_settings(N_STEP_JAC)
@given(spec=trees(), scheme=st.sampled_from(["euler", "rk4"]))
def test_random_tree_step_jacobians_match_finite_differences(spec, scheme):
    """``step_jacobians`` (the slow reference) = central FD of ``step`` on the manifold."""
    robot = load(spec)
    check_loaded(robot, spec)
    disc = make_discretization(robot, DT, scheme)
    man = FDManifold(robot)
    x, u, _ = sample(robot, spec.seed)
    xn, Fx, Fu = disc.step_jacobians(x, u)
    np.testing.assert_allclose(xn, disc.step(x, u), rtol=0, atol=1e-12)
    assert pin.isNormalized(robot.model, xn[: robot.nq], 1e-9)
    assert_close(Fx, fd_state_jacobian(lambda y: disc.step(y, u), man, x), f"{scheme} F_x")
    assert_close(Fu, fd_control_jacobian(lambda w: disc.step(x, w), man, u), f"{scheme} F_u")


@_fd_settings(N_ROLLOUT_JAC)
@given(spec=trees(), scheme=st.sampled_from(["euler", "rk4"]), N=st.integers(1, 4))
def test_random_tree_rollout_jacobians_match_reference_and_fd(spec, scheme, N):
    """The fast sweep equals the slow per-step reference to rounding, and its
    end-to-end product equals the FD of the whole rollout w.r.t. ``x0`` and ``u_0``."""
    robot = load(spec)
    disc = make_discretization(robot, DT, scheme)
    man = FDManifold(robot)
    x0, _, rng = sample(robot, spec.seed)
    U = 2.0 * rng.normal(size=(N, robot.nu))
    X, Fx, Fu = (a.copy() for a in disc.rollout_jacobians(x0, U))
    np.testing.assert_allclose(X, disc.rollout(x0, U).copy(), rtol=0, atol=1e-12)
    for k in range(N):
        xn, Fx_ref, Fu_ref = disc.step_jacobians(X[k], U[k])
        np.testing.assert_allclose(X[k + 1], xn, rtol=0, atol=1e-12)
        assert_close(Fx[k], Fx_ref, f"fast F_x[{k}]", rtol=1e-9, atol=1e-12)
        assert_close(Fu[k], Fu_ref, f"fast F_u[{k}]", rtol=1e-9, atol=1e-12)
    # chain rule over the horizon against the FD of the final state
    Phi = np.eye(robot.ndx)
    for k in range(N):
        Phi = Fx[k] @ Phi
    G = Fu[0].copy()
    for k in range(1, N):
        G = Fx[k] @ G

    def final_from_x0(y):
        return disc.rollout(y, U)[-1].copy()

    def final_from_u0(w):
        U2 = U.copy()
        U2[0] = w
        return disc.rollout(x0, U2)[-1].copy()

    assert_close(Phi, fd_state_jacobian(final_from_x0, man, x0), f"{scheme} dx_N/dx_0")
    assert_close(G, fd_control_jacobian(final_from_u0, man, U[0].copy()), f"{scheme} dx_N/du_0")


@_fd_settings(N_GRADIENT)
@given(spec=trees(), scheme=st.sampled_from(["euler", "rk4"]), N=st.integers(1, 6), terminal=st.booleans())
def test_random_tree_value_and_gradient_match_finite_differences(spec, scheme, N, terminal):
    """``value_and_gradient`` (discrete adjoint) = central FD of ``cost`` w.r.t. every control,
    and the costate ``rho_0`` = FD of the cost w.r.t. ``x0`` on the manifold."""
    robot = load(spec)
    man = FDManifold(robot)
    x0, _, rng = sample(robot, spec.seed)
    x_goal = man.random_state(rng, velocity_scale=0.5)
    ndx = robot.ndx
    Q = rng.uniform(0.5, 2.0, size=ndx)
    P = np.diag(rng.uniform(0.5, 2.0, size=ndx)) if terminal else None
    cost = QuadraticCost(robot, Q=Q, x_goal=x_goal, P=P)
    problem = ControlProblem(robot, cost, horizon=N * DT, dt=DT, scheme=scheme)
    assert problem.N == N
    U = 2.0 * rng.normal(size=(N, robot.nu))
    J, grad = problem.value_and_gradient(x0, U)
    assert np.isfinite(J) and grad.shape == (N, robot.nu)
    assert J == pytest.approx(problem.cost(x0, U), rel=1e-12, abs=1e-15)
    g_fd = np.empty_like(U)
    for k in range(N):
        for i in range(robot.nu):
            E = np.zeros_like(U)
            E[k, i] = H
            g_fd[k, i] = (problem.cost(x0, U + E) - problem.cost(x0, U - E)) / (2 * H)
    # rounding of J (~1e-16 |J| / h) bounds what any FD can resolve
    assert_close(grad, g_fd, f"{scheme} dJ/dU", atol=1e-9 * max(1.0, abs(J)))
    rho0 = problem.adjoint(x0, U).rho[0]
    rho_fd = np.empty(ndx)
    for i in range(ndx):
        e = np.zeros(ndx)
        e[i] = H
        rho_fd[i] = (problem.cost(man.integrate(x0, e), U) - problem.cost(man.integrate(x0, -e), U)) / (2 * H)
    assert_close(rho0, rho_fd, f"{scheme} dJ/dx0", atol=1e-9 * max(1.0, abs(J)))


# --------------------------------------------------------------------------- malformed URDF
_BAD_NUMBERS = ["abc", "nan", "NaN", "inf", "-inf", "1e999", "0x1G", "1..2", "--1"]
_NUMERIC_ATTR = r'(xyz|rpy|value|ixx|ixy|ixz|iyy|iyz|izz|lower|upper|effort|velocity)="([^"]*)"'


MUTATIONS = (
    "truncated",
    "bad_number",
    "missing_parent",
    "missing_child",
    "unknown_link",
    "cycle",
    "duplicate_joint",
    "duplicate_link",
    "nan_mass",
    "negative_mass",
    "non_robot_root",
    "binary_garbage",
    "empty",
    "zero_axis",
    "unknown_type",
    "negative_inertia",
    "char_edit",
    "bytes",
)


@st.composite
def malformed_urdfs(draw, kind: str):
    """``(kind, text, must_fail)``: a valid tree's URDF after one mutation of ``kind``.
    ``must_fail`` is False only for mutations that may leave a valid document
    (random character edits)."""
    import re

    spec = draw(trees(max_joints=4))
    text = to_urdf(spec)
    joints = re.findall(r'<joint name="(joint\d+)"', text)
    if kind == "truncated":
        end = text.rindex("</robot>")
        return kind, text[: draw(st.integers(0, end))], True
    if kind == "bad_number":
        matches = list(re.finditer(_NUMERIC_ATTR, text))
        m = draw(st.sampled_from(matches))
        parts = m.group(2).split()
        parts[draw(st.integers(0, len(parts) - 1))] = draw(st.sampled_from(_BAD_NUMBERS))
        new = f'{m.group(1)}="{" ".join(parts)}"'
        return kind, text[: m.start()] + new + text[m.end() :], True
    if kind in ("missing_parent", "missing_child"):
        tag = "parent" if kind == "missing_parent" else "child"
        found = list(re.finditer(rf'\s*<{tag} link="[^"]*"/>', text))
        m = draw(st.sampled_from(found))
        return kind, text[: m.start()] + text[m.end() :], True
    if kind == "unknown_link":
        found = list(re.finditer(r'<(parent|child) link="([^"]*)"/>', text))
        m = draw(st.sampled_from(found))
        return kind, text[: m.start()] + f'<{m.group(1)} link="no_such_link"/>' + text[m.end() :], True
    if kind == "cycle":
        leaf = f"link{spec.n_joints}"
        extra = (
            f'  <joint name="closing" type="revolute"><parent link="{leaf}"/><child link="link0"/>'
            f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
        )
        return kind, text.replace("</robot>", extra + "</robot>"), True
    if kind == "duplicate_joint":
        if len(joints) < 2:
            extra = (
                '  <link name="extra"/>\n  <joint name="joint1" type="revolute"><parent link="link0"/>'
                '<child link="extra"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n'
            )
            return kind, text.replace("</robot>", extra + "</robot>"), True
        return kind, text.replace(f'<joint name="{joints[-1]}"', f'<joint name="{joints[0]}"'), True
    if kind == "duplicate_link":
        return kind, text.replace("</robot>", '  <link name="link0"/>\n</robot>'), True
    if kind in ("nan_mass", "negative_mass"):
        value = draw(st.sampled_from(["nan", "NaN", "inf"])) if kind == "nan_mass" else "-1.5"
        found = list(re.finditer(r'<mass value="[^"]*"/>', text))
        m = draw(st.sampled_from(found))
        return kind, text[: m.start()] + f'<mass value="{value}"/>' + text[m.end() :], True
    if kind == "non_robot_root":
        tag = draw(st.sampled_from(["sdf", "model", "Robot", "html"]))
        return kind, text.replace("<robot ", f"<{tag} ").replace("</robot>", f"</{tag}>"), True
    if kind == "binary_garbage":
        data = draw(st.binary(min_size=0, max_size=300))
        return kind, draw(st.sampled_from(["", text[:200]])) + data.decode("latin-1"), True
    if kind == "empty":
        return kind, draw(st.sampled_from(["", "   ", "\n", "<?xml version='1.0'?>"])), True
    if kind == "zero_axis":
        found = list(re.finditer(r'<axis xyz="[^"]*"/>', text))
        m = draw(st.sampled_from(found))
        return kind, text[: m.start()] + '<axis xyz="0 0 0"/>' + text[m.end() :], True
    if kind == "unknown_type":
        j = draw(st.sampled_from(joints))
        bad = draw(st.sampled_from(["spherical", "REVOLUTE", "", "hinge"]))
        return kind, re.sub(rf'(<joint name="{j}" type=")[^"]*"', rf'\g<1>{bad}"', text), True
    if kind == "negative_inertia":
        attr = draw(st.sampled_from(["ixx", "iyy", "izz"]))
        found = list(re.finditer(rf'{attr}="[^"]*"', text))
        m = draw(st.sampled_from(found))
        return kind, text[: m.start()] + f'{attr}="-0.5"' + text[m.end() :], True
    if kind == "bytes":
        return kind, text.encode(), True
    # char_edit: overwrite a few random characters (the document may stay valid)
    chars = list(text)
    for _ in range(draw(st.integers(1, 5))):
        i = draw(st.integers(0, len(chars) - 1))
        chars[i] = draw(st.sampled_from(list('<>/"= x0-.e\x00') + ["&"]))
    return kind, "".join(chars), False


def run_urdf_fuzz(n: int) -> dict:
    """Feed ``n`` malformed documents to :meth:`Robot.from_urdf_string`; returns counts per
    kind. Raises AssertionError when a document that must fail loads, or when anything
    other than an :class:`NvcError` escapes."""
    counts: dict[str, list[int]] = {}
    per_kind = -(-n // len(MUTATIONS))

    @settings(
        max_examples=per_kind,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
        phases=[Phase.generate],
    )
    @given(data=st.data(), floating=st.booleans())
    def fuzz(kind, data, floating):
        case = data.draw(malformed_urdfs(kind), label="case")
        kind, text, must_fail = case
        c = counts.setdefault(kind, [0, 0])
        try:
            robot = Robot.from_urdf_string(text, floating_base=floating)
        except NvcError as exc:
            c[0] += 1
            assert str(exc), kind
            return
        except Exception as exc:  # noqa: BLE001 - the property is "only NvcError escapes"
            raise AssertionError(f"{kind}: {type(exc).__name__}: {exc}\n--- document ---\n{text!r}") from None
        c[1] += 1
        assert not must_fail, f"{kind}: loaded without error\n--- document ---\n{text}"
        assert np.all(np.isfinite(robot.model.inertias[1].inertia)), kind

    for kind in MUTATIONS:
        fuzz(kind)
    return counts


def test_malformed_urdf_raises_typed_error_in_child_interpreter():
    """A crash (segfault, abort) in the parser fails this test rather than killing pytest."""
    here = os.path.dirname(os.path.abspath(__file__))
    code = textwrap.dedent(
        f"""
        import json, sys
        sys.path.insert(0, {here!r})
        from test_properties import run_urdf_fuzz
        print(json.dumps(run_urdf_fuzz({N_FUZZ})))
        """
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(here), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, f"child exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}"
    import json

    counts = json.loads(proc.stdout.strip().splitlines()[-1])
    assert sum(sum(c) for c in counts.values()) >= N_FUZZ
    assert sorted(counts) == sorted(MUTATIONS), counts
    for kind, (failed, loaded) in counts.items():
        assert failed + loaded >= N_FUZZ // len(MUTATIONS), (kind, failed, loaded)


if __name__ == "__main__":  # python tests/test_properties.py --fuzz-urdf 500
    n = int(sys.argv[sys.argv.index("--fuzz-urdf") + 1]) if "--fuzz-urdf" in sys.argv else N_FUZZ
    print(run_urdf_fuzz(n))
