"""An arm's tool tasks: the tool frame to a pose or along a path, with NVC on the feedback rollout.

* :func:`arm_task`: the problem and controller (:mod:`.problem`), a
  :class:`~nvc_pin.ocp.frame_cost.FramePoseCost` on top of the reach's choices;
* targets (:mod:`.targets`): :class:`PoseTarget`, :class:`CirclePath`, :class:`Figure8Path`,
  :class:`WaypointPath`, :class:`MovingTarget`;
* :func:`run_arm_task`, :func:`sweep_targets`, :func:`random_poses` (:mod:`.run`);
* :func:`tool_frame`, :func:`solve_ik` (:mod:`.kinematics`).
"""

from .controller import ArmTaskNVC
from .kinematics import pose_error, solve_ik, tool_frame
from .problem import ArmTask, arm_task
from .run import ArmRun, ToolErrors, random_poses, run_arm_task, sweep_targets
from .targets import (
                      CirclePath,
                      Figure8Path,
                      MovingTarget,
                      PoseTarget,
                      Target,
                      WaypointPath,
                      parse_pose,
                      pose_from_xyz_rpy,
)

__all__ = ["ArmRun", "ArmTask", "ArmTaskNVC", "CirclePath", "Figure8Path", "MovingTarget", "PoseTarget", "Target",
           "ToolErrors", "WaypointPath", "arm_task", "parse_pose", "pose_error", "pose_from_xyz_rpy", "random_poses",
           "run_arm_task", "solve_ik", "sweep_targets", "tool_frame"]
