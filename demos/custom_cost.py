"""A cost you write yourself: the UR5's tool frame to a point in space, with its exact gradient.

A cost subclasses :class:`~nvc_pin.ocp.Cost` and gives NVC three things (what
:class:`~nvc_pin.ocp.problem.ControlProblem` calls):

* ``robot``: the :class:`~nvc_pin.Robot` it is for;
* ``total(X, U, dt)``: ``J`` of states ``X`` (N+1, nq+nv) under controls ``U`` (N, nu);
* ``total_and_gradients(X, U, dt)``: ``(J, Gx, Gu)`` with ``Gx[k] = dJ/dx_k`` on the tangent
  space (N+1, 2nv) and ``Gu[k] = dJ/du_k`` (N, nu), or ``Gu = None`` when ``J`` does not depend on ``U``.

Here ``J = sum_k dt (w_p/2 |p(q_k) - p*|^2 + w_v/2 |v_k|^2 + r/2 |u_k - g(q*)|^2)
+ 10 (w_p/2 |p(q_N) - p*|^2 + w_v/2 |v_N|^2)``, ``p(q)`` the position of frame ``tool0``. Its gradient
in ``q`` is ``w_p J_p(q)^T (p - p*)`` with ``J_p`` the translational rows of Pinocchio's frame Jacobian
in the ``LOCAL_WORLD_ALIGNED`` frame; the script checks it against central finite differences first.

What you see (headless): the gradient check, then the distance of the tool to the target every
half second of a closed loop on an RK4 plant (not the controller's Euler model), falling from
17 cm to below a millimetre within 4 s::

    python demos/custom_cost.py [--duration 5]
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from nvc_pin import NVC, ControlProblem, Robot, simulate
from nvc_pin.ocp import Cost
from nvc_pin.sim.plants import make_plant


class ToolPositionCost(Cost):
    """``J`` of a tool frame's distance to a target point, with its exact gradient (see the module)."""

    def __init__(self, robot: Robot, frame: str, target, w_p: float = 2e3, w_v: float = 50.0, r: float = 1e-3,
                 u_ref=None):
        self.robot = robot
        self.frame = robot.model.getFrameId(frame)
        self.target = np.asarray(target, dtype=float)
        self.w_p, self.w_v, self.r = w_p, w_v, r
        self.u_ref = np.zeros(robot.nu) if u_ref is None else np.asarray(u_ref, dtype=float)
        self.data = robot.model.createData()

    def _position(self, q: np.ndarray, jacobian: bool):
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[self.frame].translation - self.target
        if not jacobian:
            return p, None
        J = pin.computeFrameJacobian(model, data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        return p, J

    def _terms(self, X: np.ndarray, U: np.ndarray, dt: float, gradients: bool):
        nq, nv = self.robot.nq, self.robot.nv
        N = U.shape[0]
        Gx = np.zeros((N + 1, 2 * nv)) if gradients else None
        J = 0.0
        for k in range(N + 1):
            weight = dt if k < N else 10.0  # running cost, then the terminal one
            p, Jp = self._position(X[k, :nq], gradients)
            v = X[k, nq:]
            J += weight * (0.5 * self.w_p * p @ p + 0.5 * self.w_v * v @ v)
            if gradients:
                Gx[k, :nv] = weight * self.w_p * (Jp.T @ p)  # dJ/dq on the tangent space
                Gx[k, nv:] = weight * self.w_v * v
        E = U - self.u_ref
        J += 0.5 * dt * self.r * float(np.sum(E * E))
        return J, Gx, (dt * self.r * E if gradients else None)

    def total(self, X, U, dt):
        return self._terms(X, U, dt, gradients=False)[0]

    def total_and_gradients(self, X, U, dt):
        return self._terms(X, U, dt, gradients=True)


def check_gradient(problem: ControlProblem, x0: np.ndarray, U: np.ndarray, h: float = 1e-6) -> float:
    """Largest relative difference between ``dJ/dU`` (discrete adjoint through the cost's
    gradient) and central finite differences of ``J``, over a few entries."""
    _, grad = problem.value_and_gradient(x0, U)
    worst = 0.0
    for k, i in [(0, 0), (3, 1), (7, 2), (12, 5)]:
        dU = np.zeros_like(U)
        dU[k, i] = h
        fd = (problem.cost(x0, U + dU) - problem.cost(x0, U - dU)) / (2 * h)
        worst = max(worst, abs(fd - grad[k, i]) / max(1e-9, abs(fd)))
    return worst


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time [s] (default 5)")
    args = ap.parse_args(argv)

    robot = Robot.from_example_robot_data("ur5")
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])
    x0 = np.concatenate([q0, np.zeros(robot.nv)])
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    target = data.oMf[robot.model.getFrameId("tool0")].translation + np.array([0.1, 0.1, -0.1])
    gravity = pin.computeGeneralizedGravity(robot.model, data, q0)  # holding the start posture
    cost = ToolPositionCost(robot, "tool0", target, u_ref=gravity)
    problem = ControlProblem(robot, cost, horizon=0.5, dt=0.01)
    U0 = np.tile(gravity, (problem.N, 1))
    print(f"gradient check: largest relative error against finite differences {check_gradient(problem, x0, U0):.1e}")

    # eq. (8)'s metric R in acceleration units: a torque on a light wrist costs what the same joint
    # acceleration costs on the shoulder, so one update does not spend itself on the wrist
    Minv = np.linalg.inv(pin.crba(robot.model, data, q0))
    R = 0.01 * np.diag(robot.actuation.T @ Minv @ robot.actuation)
    controller = NVC(problem, R=R, gamma=0.3, iterations=4, max_backtracks=20, U_init=U0)
    plant = make_plant("rk4", robot, problem.dt)

    def report(i, t, x, u):
        if (i + 1) % 50 == 0:
            distance = np.linalg.norm(cost._position(x[: robot.nq], False)[0])
            print(f"  t = {t + problem.dt:4.1f} s: tool {100 * distance:6.2f} cm from the target")

    result = simulate(controller, x0, args.duration, plant=plant, callback=report)
    final = float(np.linalg.norm(cost._position(result.states[-1, : robot.nq], False)[0]))
    print(f"final distance {100 * final:.2f} cm ({result.status_text}); compute per step "
          f"{result.compute_ms()['median']:.2f} ms")
    return {"final_distance_m": final, "status": result.status_text}


if __name__ == "__main__":
    main()
