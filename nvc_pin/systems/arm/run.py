"""Closed-loop tool tasks on a plant: one task (:func:`run_arm_task`), random reachable poses
(:func:`random_poses`, :func:`sweep_targets`), and the tool's errors of a run (:class:`ToolErrors`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from ...model.robot import Robot
from ...ocp.frame_cost import frame_id
from ...sim.closed_loop import SimulationResult, simulate
from ...sim.plants import PlantSpec
from ...validation import check_count, positive_float
from ..reach.postures import bounded_joints, random_goals
from .kinematics import pose_error, ready_posture
from .problem import ArmTask, arm_task
from .targets import PoseTarget

#: a pose counts as reached within these [m, rad] (2 mm, 2 deg)
POSITION_TOL, ANGLE_TOL = 2e-3, np.radians(2.0)
#: simulated time of a reach of a pose [s]
DURATION = 5.0


@dataclass
class ToolErrors:
    """The tool against the target over a run: ``times`` (K,) [s], ``position`` (K,) [m], ``angle``
    (K,) [rad], the tool's and the target's positions (K, 3) [m] and the target poses (K, 4, 4)."""

    times: np.ndarray
    position: np.ndarray
    angle: np.ndarray
    tool: np.ndarray
    target: np.ndarray
    target_poses: np.ndarray

    @classmethod
    def of(cls, task: ArmTask, times: np.ndarray, states: np.ndarray, target=None) -> ToolErrors:
        """The errors of ``task``'s tool along ``states`` at ``times`` [s], against ``target`` (a
        :class:`~.targets.Target`; default the task's)."""
        target = task.target if target is None else target
        robot = task.problem.robot
        model, data = robot.model, robot.model.createData()
        fid = frame_id(robot, task.frame)
        K = len(times)
        pos, ang = np.empty(K), np.empty(K)
        tool, tgt, H = np.empty((K, 3)), np.empty((K, 3)), np.empty((K, 4, 4))
        for i, (t, x) in enumerate(zip(times, states)):
            pin.framesForwardKinematics(model, data, x[: robot.nq])
            M, T = data.oMf[fid], target.pose_at(float(t))
            pos[i], ang[i] = pose_error(M, T)
            tool[i], tgt[i], H[i] = M.translation, T.translation, T.homogeneous
        return cls(np.asarray(times, dtype=float), pos, ang, tool, tgt, H)

    def rms_position(self, after: float = 0.0) -> float:
        """RMS position error [m] over the times ``>= after`` [s]."""
        m = self.times >= after
        return float(np.sqrt(np.mean(self.position[m] ** 2))) if m.any() else float("nan")

    def max_position(self, after: float = 0.0) -> float:
        m = self.times >= after
        return float(self.position[m].max()) if m.any() else float("nan")


@dataclass
class ArmRun:
    """One closed-loop tool task: the task, the run, the tool's errors and the limits' use."""

    task: ArmTask
    result: SimulationResult
    errors: ToolErrors
    plant_kind: str

    @property
    def final_position(self) -> float:
        return float(self.errors.position[-1])

    @property
    def final_angle(self) -> float:
        return float(self.errors.angle[-1])

    def reached(self, position_tol: float = POSITION_TOL, angle_tol: float = ANGLE_TOL) -> bool:
        """Completed (no divergence), inside the joint limits, and the final pose within the tolerances."""
        return (self.result.status.value == "completed" and self.limit_violation() <= 0.0
                and self.final_position <= position_tol and self.final_angle <= angle_tol)

    def limit_violation(self) -> float:
        """The largest excursion [rad or m] of a bounded joint beyond its position limits (0: inside)."""
        X = self.result.states
        worst = 0.0
        for b in bounded_joints(self.task.problem.robot):
            q = X[:, b.idx_q]
            worst = max(worst, float(np.max(np.maximum(q - b.upper, b.lower - q))))
        return max(0.0, worst)

    def torque_share(self) -> float:
        """The largest ``|u| / u_max`` of the applied torques (1: at a limit)."""
        hi = np.asarray(self.task.reach.settings.u_max)
        return float(np.max(np.abs(self.result.controls) / hi))

    def summary(self, after: float = 0.0) -> dict:
        """JSON-ready: status, final errors [m, deg], RMS after ``after`` [s], limits, compute."""
        ms = self.result.compute_ms()
        return {"status": self.result.status.value, "reason": self.result.reason, "plant_kind": self.plant_kind,
                "final_position_m": self.final_position, "final_angle_deg": float(np.degrees(self.final_angle)),
                "rms_position_m": self.errors.rms_position(after), "max_position_m": self.errors.max_position(after),
                "after_s": after, "limit_violation": self.limit_violation(), "torque_share": self.torque_share(),
                "reached": self.reached(), "dt": self.task.problem.dt, "compute_ms_median": ms["median"],
                "compute_ms_p90": ms["p90"], "torque_rate": self.result.plant.get("torque_rate")}


def with_torque_rate(plant: PlantSpec | str, torque_rate: float | None) -> PlantSpec:
    """The plant's spec with ``torque_rate`` [Hz] (``None``: the spec's own, else zero-order hold)."""
    spec = plant if isinstance(plant, PlantSpec) else PlantSpec(kind=plant)
    return spec if torque_rate is None else replace(spec, torque_rate=torque_rate)


def run_arm_task(task: ArmTask, duration: float = DURATION, plant: PlantSpec | str = "mujoco", *,
                 torque_rate: float | None = 1000.0, progress: bool = False, callback=None) -> ArmRun:
    """Run ``task``'s controller on ``plant`` for ``duration`` [s] from its start at rest.

    Args:
        task: an :func:`~.problem.arm_task`.
        plant: a :class:`~nvc_pin.sim.plants.PlantSpec` or a kind (``"mujoco"``, ``"rk4"``).
        torque_rate: the feedback law between updates at this rate [Hz] (``None``: the plant spec's
            own, zero-order hold without one).
        callback: ``simulate``'s ``callback(i, t, x, u)``.
    """
    spec = with_torque_rate(plant, torque_rate)
    robot = task.problem.robot
    built = spec.build(robot, task.problem.dt)
    options = spec.sim_options()
    result = simulate(task.controller(), task.x_start, positive_float(duration, "duration"), plant=built,
                      progress=progress, callback=callback, **options)
    return ArmRun(task, result, ToolErrors.of(task, result.times, result.states), spec.kind)


def random_poses(robot: Robot, frame: str, count: int, seed: int = 0, start_q=None, *, low: float = 0.4,
                 high: float = 0.8) -> tuple[list[pin.SE3], np.ndarray]:
    """``count`` reachable poses of ``frame``: the forward kinematics of random postures inside the
    limits, those of the posture sweep (:func:`~nvc_pin.systems.reach.random_goals`: every joint
    ``U(low, high)`` [rad] from the start with a random sign, clipped a margin inside the limits).
    Returns ``(poses, postures (count, nq))``."""
    count = check_count("count", count, 1)
    model, data = robot.model, robot.model.createData()
    q0 = ready_posture(robot, frame) if start_q is None else start_q
    qs = random_goals(robot, q0, count, seed, low, high)
    fid = frame_id(robot, frame)
    poses = []
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        poses.append(data.oMf[fid].copy())
    return poses, np.array(qs)


def sweep_targets(robot: Robot, count: int, seed: int = 0, *, frame: str | None = None,
                  duration: float = DURATION, plant: PlantSpec | str = "mujoco", start_q=None,
                  torque_rate: float | None = 1000.0, progress: bool = False, **options) -> dict:
    """Reach ``count`` random reachable poses (:func:`random_poses`), each from the start at rest (the
    posture each pose was made from is the inverse kinematics' first guess).

    Returns:
        JSON-ready ``{"robot", "frame", "count", "seed", "plant", "reached", "final_position_max_m",
        "final_angle_max_deg", "limit_violation_max", "torque_share_max", "compute_ms_median",
        "runs": [per pose: its summary, the pose, ...]}``; an unreachable pose from the start (its
        inverse kinematics fails) counts as not reached, with the reason.
    """
    from ...exceptions import InvalidParameter
    from .kinematics import tool_frame

    frame = tool_frame(robot) if frame is None else frame
    q0 = ready_posture(robot, frame) if start_q is None else start_q
    poses, postures = random_poses(robot, frame, count, seed, q0)
    runs, compute = [], []
    for pose, q in zip(poses, postures):
        try:
            task = arm_task(robot, PoseTarget(pose), frame, q0, target_q=q, **options)
        except InvalidParameter as exc:
            runs.append({"reached": False, "status": "not started", "reason": str(exc),
                         "target": pose.homogeneous.tolist()})
            continue
        run = run_arm_task(task, duration, plant, torque_rate=torque_rate, progress=progress)
        compute.append(run.result.compute_times)
        runs.append({**run.summary(), "target": pose.homogeneous.tolist()})
    done = [r for r in runs if "final_position_m" in r]
    c = np.concatenate(compute) * 1e3 if compute else np.array([np.nan])
    return {
        "robot": robot.name, "frame": frame, "count": count, "seed": seed,
        "plant": plant.kind if isinstance(plant, PlantSpec) else plant, "duration": duration,
        "reached": sum(bool(r["reached"]) for r in runs),
        "final_position_max_m": max((r["final_position_m"] for r in done), default=float("nan")),
        "final_angle_max_deg": max((r["final_angle_deg"] for r in done), default=float("nan")),
        "limit_violation_max": max((r["limit_violation"] for r in done), default=float("nan")),
        "torque_share_max": max((r["torque_share"] for r in done), default=float("nan")),
        "compute_ms_median": float(np.median(c)), "compute_ms_p90": float(np.percentile(c, 90)),
        "runs": runs,
    }
