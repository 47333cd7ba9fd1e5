"""A tool task driven from the Meshcat page: sliders move the target while NVC runs (:func:`run_interactive`).

The loop is :func:`~nvc_pin.sim.closed_loop.simulate` paced to the wall clock. Before each control
update the target becomes the sliders' pose (:class:`~nvc_pin.viz.controls.TargetControls`), so the
controller (:class:`~.controller.ArmTaskNVC` on a :class:`~.targets.MovingTarget`) follows it; the
pause button holds the loop (the plant and the clock stop; Ctrl-C still ends it), and each press of
the push button kicks the tool: the joint velocity that moves it at :data:`PUSH_SPEED` [m/s] along
the world's ``y`` is added to the plant's state. The view (:class:`~nvc_pin.viz.arm_view.ArmTaskView`)
draws the robot, the target's frame and both paths as the run goes; the run's tool and target
positions come back for a recording.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ...ocp.frame_cost import frame_id
from ...sim.closed_loop import simulate
from ...sim.plants import PlantSpec
from .problem import arm_task
from .run import ArmRun, ToolErrors, with_torque_rate
from .targets import MovingTarget, Target

#: the tool's speed a push gives it [m/s]
PUSH_SPEED = 0.3


def tool_push(robot, frame: str, x: np.ndarray, speed: float = PUSH_SPEED) -> np.ndarray:
    """``x`` with the joint velocity added that moves ``frame``'s origin at ``speed`` [m/s] along
    the world's ``y`` (least squares on the LOCAL_WORLD_ALIGNED translation Jacobian)."""
    model = robot.model
    J = pin.computeFrameJacobian(model, model.createData(), x[: robot.nq], frame_id(robot, frame),
                                 pin.LOCAL_WORLD_ALIGNED)[:3]
    out = np.array(x, dtype=float)
    out[robot.nq:] += np.linalg.lstsq(J, np.array([0.0, speed, 0.0]), rcond=None)[0]
    return out


def run_interactive(robot, server, duration: float, *, frame: str | None = None, start_q=None,
                    plant: PlantSpec | str = "mujoco", torque_rate: float | None = 1000.0, realtime: float = 1.0,
                    on_step: Callable[[float, np.ndarray], None] | None = None,
                    stop_event: threading.Event | None = None, **options) -> ArmRun:
    """Run a tool task for ``duration`` [s] of simulated time, its target set by the page's sliders.

    Args:
        robot: a fixed-base arm; server: a started :class:`~nvc_pin.viz.server.MeshcatServer` (or its
            handle).
        frame, start_q, options: as :func:`~.problem.arm_task`; the first target is the tool where it starts.
        plant, torque_rate: as :func:`~.run.run_arm_task`.
        realtime: simulated seconds per wall-clock second (the loop sleeps when ahead).
        on_step: ``on_step(t, x)`` after each control step (tests read the run through it).
        stop_event: once set (by another thread), the run ends with status ``stopped``.
    """
    from ...viz.arm_view import ArmTaskView
    from ...viz.controls import TargetControls
    from .kinematics import ready_posture, tool_frame

    frame = tool_frame(robot) if frame is None else frame
    q0 = ready_posture(robot, frame) if start_q is None else np.asarray(start_q, dtype=float)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    start = data.oMf[frame_id(robot, frame)].copy()
    target = MovingTarget(start)
    task = arm_task(robot, target, frame, q0, **options)
    viewer = getattr(server, "viewer", server)
    view = ArmTaskView(viewer, robot, frame)
    controls = TargetControls(server, start)
    spec = with_torque_rate(plant, torque_rate)
    built = spec.build(robot, task.problem.dt)
    hooks = _LiveHooks(robot, frame, task.problem.dt, target, controls, view, on_step, realtime)
    stop = None if stop_event is None else (lambda t, x: "stopped by the caller" if stop_event.is_set() else None)
    try:
        result = simulate(task.controller(), task.x_start, duration, plant=built, disturbance=hooks.before_step,
                          callback=hooks.after_step, stop=stop, **spec.sim_options())
    finally:
        view.flush()
        controls.close()
    errors = ToolErrors.of(task, result.times, result.states, hooks.log)
    return ArmRun(task, result, errors, spec.kind)


class _LiveHooks:
    """What the live loop does around each control step: the sliders read before it (the pause
    held, the pushes applied), the view drawn, the target logged and the clock kept after it."""

    def __init__(self, robot, frame: str, dt: float, target: MovingTarget, controls, view, on_step, realtime: float):
        self.robot, self.frame, self.dt, self.target = robot, frame, dt, target
        self.controls, self.view, self.on_step, self.realtime = controls, view, on_step, realtime
        self.wall0, self.paused_for = time.monotonic(), 0.0
        self.log = MovingTargetLog(target, [])

    def before_step(self, t: float, x: np.ndarray) -> np.ndarray:
        while self.controls.paused:  # the loop holds; the page stays live
            p0 = time.monotonic()
            time.sleep(0.05)
            self.paused_for += time.monotonic() - p0
        self.target.set(self.controls.pose())
        for _ in range(self.controls.pop_pushes()):
            x = tool_push(self.robot, self.frame, x)
        return x

    def after_step(self, i: int, t: float, x: np.ndarray, u: np.ndarray) -> None:
        self.log(t)
        self.view.update(x[: self.robot.nq], self.target.pose_at(t))
        if self.on_step is not None:
            self.on_step(t + self.dt, x)
        ahead = (t + self.dt) / self.realtime - (time.monotonic() - self.wall0 - self.paused_for)
        if ahead > 0:
            time.sleep(ahead)


class MovingTargetLog(Target):
    """The moving target's pose after each control step (``times`` [s], ``poses``), itself a target:
    :meth:`pose_at` is the pose logged last at or before ``t``."""

    kind = "logged"

    def __init__(self, target: MovingTarget, poses: list):
        self.target, self.poses, self.times = target, poses, [0.0]
        poses.append(target.pose_at(0.0))

    def __call__(self, t: float) -> None:
        self.times.append(t)
        self.poses.append(self.target.pose_at(t))

    def pose_at(self, t: float) -> pin.SE3:
        i = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.poses) - 1))
        return self.poses[i].copy()
