"""A Pinocchio plant of a legged robot: the scheduled contact dynamics on a finer integrator.

:class:`ContactRK4Plant` integrates the same robot with classical RK4 at ``substep`` (1 ms by default,
20 substeps per 20 ms control period): each foot is held where it touched down, by a
``constraintDynamics`` contact with stiff Baumgarte gains, and a touchdown is a plastic impulse. The
contact set follows the gait's clock, like the controller's model; the differences are the
integrator (RK4 at 1 ms against semi-implicit Euler at the control period), the anchors (fixed at each
touchdown against re-anchored at every update) and the feedback law applied between updates at the
substep rate. Its contacts are bilateral (no friction cone, no lift-off): MuJoCo
(:class:`~nvc_pin.sim.plants.mujoco_legged.MujocoLeggedPlant`) is the plant with real contacts.

It has the legged plant interface the closed loop uses: ``reset``, ``step_with(law)``,
``set_base_force``, ``foot_positions``, ``foot_forces``, ``base_on_ground``, ``describe``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidParameter
from ...validation import as_vector
from .contact import ContactModes
from .gait import Gait
from .robots import LeggedRobot


class ContactRK4Plant:
    """RK4 on the gait's contact schedule (see the module).

    Args:
        legged: the robot; gait: the contact schedule; ts: control period [s];
        substep: integration step [s] (``ts`` a whole multiple of it);
        kp, kd: the plant's Baumgarte gains [1/s^2], [1/s] holding each foot at its touchdown point.
    """

    name = "rk4"

    def __init__(self, legged: LeggedRobot, gait: Gait, ts: float, substep: float = 0.001, kp: float = 1e4,
                 kd: float = 200.0):
        n = ts / substep
        if not (substep > 0 and abs(n - round(n)) < 1e-9 and round(n) >= 1):
            raise InvalidParameter("substep", substep, f"a positive step dividing ts = {ts} s")
        self.legged, self.gait, self.ts, self.substep, self.nstep = legged, gait, float(ts), float(substep), int(round(n))
        robot = legged.robot
        self.model = robot.model
        self.modes = ContactModes(robot.model, robot.actuation, legged.foot_ids, kp, kd)
        self.B = robot.actuation
        self._data = robot.model.createData()
        self.t = 0.0
        self._x = legged.x_stand.copy()
        self._force = np.zeros(3)
        self._down = np.ones(len(legged.feet), dtype=bool)

    def reset(self, x0, t0: float = 0.0) -> None:
        """Start at ``x0`` (nq+nv,) at time ``t0`` [s]; feet down at ``t0`` are anchored where they are."""
        self._x = self.legged.robot.validate_state(x0, "x0").copy()
        self.t = float(t0)
        self._down = self.gait.down(self.t)
        self.modes.anchor(self._x[: self.model.nq], self._down)

    def set_base_force(self, f) -> None:
        """A constant world-frame force (3,) [N] on the base origin until changed; ``None`` clears."""
        self._force = np.zeros(3) if f is None else as_vector(f, 3, "f")

    def _tau(self, q, u):
        tau = self.B @ u
        if np.any(self._force):
            R = pin.Quaternion(q[3:7]).toRotationMatrix()
            tau = tau.copy()
            tau[:3] += R.T @ self._force
        return tau

    def _f(self, x, u, down):
        nq = self.model.nq
        q, v = x[:nq], x[nq:]
        return v, self.modes.acceleration(q, v, self._tau(q, u), down)

    def _rk4(self, x, u, down, h):
        nq, model = self.model.nq, self.model
        def shifted(x, dv, da, c):
            return np.concatenate([pin.integrate(model, x[:nq], c * dv), x[nq:] + c * da])
        k1 = self._f(x, u, down)
        k2 = self._f(shifted(x, *k1, h / 2), u, down)
        k3 = self._f(shifted(x, *k2, h / 2), u, down)
        k4 = self._f(shifted(x, *k3, h), u, down)
        dq = (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]) / 6
        dv = (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]) / 6
        return shifted(x, dq, dv, h)

    def step_with(self, law) -> np.ndarray:
        """One control period with ``u = law(i, x_i)`` at each substep ``i``; the state after it."""
        x, h, nq = self._x, self.substep, self.model.nq
        for i in range(self.nstep):
            down = self.gait.down(self.t + 1e-9)
            new = down & ~self._down
            if np.any(new):  # touchdown: anchor the new feet where they are, then the impulse
                self.modes.add_anchors(x[:nq], new)
                x = np.concatenate([x[:nq], self.modes.impulse(x[:nq], x[nq:], down)])
            self._down = down
            u = law(i, x)
            x = self._rk4(x, u, down, h)
            self.t += h
        self._x = x
        return x.copy()

    def step(self, x, u) -> np.ndarray:
        """Zero-order hold of ``u`` over a period from ``x``."""
        if not np.array_equal(x, self._x):
            self.reset(x, self.t)
        return self.step_with(lambda i, xi: u)

    def foot_positions(self) -> np.ndarray:
        return self.legged.foot_positions(self._x[: self.model.nq], self._data)

    def foot_forces(self) -> np.ndarray:
        return self.modes.forces(self._down)

    def base_on_ground(self) -> bool:
        return bool(self._x[2] < 0.3 * self.legged.x_stand[2])

    def describe(self) -> dict:
        return {"plant": self.name, "integrator": "RK4", "substep": self.substep, "nstep": self.nstep, "ts": self.ts,
                "kp": self.modes.kp, "kd": self.modes.kd, "contacts": "bilateral, scheduled"}
