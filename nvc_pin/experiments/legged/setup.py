"""A legged task on a plant, made from a robot's name: :func:`legged_setup`.

The plant is not the controller's model: ``"mujoco"`` (:class:`~nvc_pin.sim.plants.mujoco_legged.MujocoLeggedPlant`:
the URDF in MuJoCo with foot spheres, friction and a floor, 1 ms steps) or ``"rk4"``
(:class:`~nvc_pin.systems.legged.plant.ContactRK4Plant`: the scheduled contact dynamics on RK4 at 1 ms).
``base_mass`` scales the plant's base (its mass and inertia) and leaves the controller's model alone.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...exceptions import InvalidParameter
from ...systems.legged.controller import TASKS, LeggedNVC, LeggedSettings, make_legged_controller
from ...systems.legged.gait import make_gait
from ...systems.legged.plant import ContactRK4Plant
from ...systems.legged.robots import LeggedRobot, load_legged

PLANTS = ("mujoco", "rk4")


def task_settings(legged: LeggedRobot, task: str, speed: float | None = None) -> LeggedSettings:
    """The defaults of ``task``.

    * stand: 50 Hz updates on a 0.5 s horizon of 25 steps of 20 ms.
    * trot: 10 ms steps on a 0.3 s horizon (30 steps: the update then fits in the 10 ms period on two
      cores; a 0.5 s horizon trots as well, its update about 1.5 times as long), a 0.5 s period with
      30 % of it on all four feet, a swing apex of 35 % of the standing height, the gains' control weight 3 R_u, at ``speed`` [m/s]
      (default 0.2), ``late_landing`` and ``early_landing`` on (a foot the gait has down but the
      measured state shows in the air stays in the air in the model until it can land, so that its
      leg does not get a stance's gains; one late in its swing that the measured state shows on the
      ground stays on it), and the line search's step memory (it starts at the last accepted step,
      one longer when that one achieved 80 % of its predicted decrease: one rollout per update instead
      of two, since a trot's full step is almost never accepted). The README's legged section gives,
      for go1's trot at 0.3 m/s, the time each choice undone in turn trots, and
      ``benchmarks/legged_trot_spread.py --set`` re-measures them.
    """
    if task not in TASKS:
        raise InvalidParameter("task", task, f"one of {list(TASKS)}")
    if task == "stand":
        return LeggedSettings()
    return LeggedSettings(horizon=0.3, dt=0.01, double=0.3, height=0.35 * float(legged.x_stand[2]),
                          feedback_weight=3.0, speed=0.2 if speed is None else float(speed), late_landing=True,
                          early_landing=True, step_memory=True, grow_ratio=0.8)


@dataclass
class LeggedSetup:
    """A robot, its controller and a plant for one task."""

    legged: LeggedRobot
    controller: LeggedNVC
    plant: object
    task: str

    def describe(self) -> dict:
        return {"robot": self.legged.describe(), "task": self.task,
                "settings": self.controller_settings.describe(), "cost": self.controller.problem.cost_model.describe(),
                "plant": self.plant.describe()}

    @property
    def controller_settings(self) -> LeggedSettings:
        return self.controller.legged_settings


def legged_setup(name: str, task: str = "stand", plant: str = "mujoco", *, speed: float | None = None,
                 base_mass: float = 1.0, settings: LeggedSettings | None = None, visuals: bool = False,
                 weights: dict | None = None, backend: str = "auto") -> LeggedSetup:
    """The quadruped ``name`` doing ``task`` on ``plant`` (see the module); ``weights``: tolerances
    that replace those of :meth:`LeggedWeights.from_model <nvc_pin.systems.legged.cost.LeggedWeights.from_model>`;
    ``backend``: the controller's (:func:`~nvc_pin.systems.legged.controller.make_legged_controller`).

    Raises:
        RobotNotFound, InvalidParameter: an unknown robot, task or plant, or a bad factor.
    """
    if plant not in PLANTS:
        raise InvalidParameter("plant", plant, f"one of {list(PLANTS)}")
    if not base_mass > 0:
        raise InvalidParameter("base_mass", base_mass, "a positive factor")
    legged = load_legged(name, visuals=visuals)
    s = settings or task_settings(legged, task, speed)
    if plant == "mujoco":
        from ...sim.plants.mujoco_legged import MujocoLeggedPlant

        p = MujocoLeggedPlant(legged.robot.urdf_path, legged.robot, legged.feet, s.dt * s.update_every,
                              base_mass=base_mass)
        legged = legged.with_foot_height(p.foot_radius)
    else:
        if base_mass != 1.0:
            raise InvalidParameter("base_mass", base_mass, "1.0 on the rk4 plant (it shares the controller's model; "
                                   "use --plant mujoco for a heavier base)")
        legged = legged.with_foot_height(0.02)
        p = ContactRK4Plant(legged, make_gait(task, period=s.period, double=s.double, height=s.height),
                            s.dt * s.update_every)
    w = None
    if weights:
        from dataclasses import replace

        from ...systems.legged.cost import LeggedWeights

        w = replace(LeggedWeights.from_model(legged, gait=task != "stand"), **weights)
    controller = make_legged_controller(legged, task, s, weights=w, backend=backend)
    return LeggedSetup(legged, controller, p, task)
