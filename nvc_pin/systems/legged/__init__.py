"""Floating-base legged robots from URDF under NVC: contact dynamics, gaits, costs, the closed loop.

* :mod:`.robots`: which frames are the feet, the standing state, real torque limits;
* :mod:`.gait`: the contact schedule (stand, trot) and its samples on a horizon;
* :mod:`.contact`: ``pin.constraintDynamics`` / ``pin.impulseDynamics`` per contact set, with derivatives;
* :mod:`.discretization`: semi-implicit Euler through the schedule, exact Jacobians;
* :mod:`.cost`: base pose, posture, swing feet, contact forces, torques, weights from the model;
* :mod:`.legs`: leg inverse kinematics; :mod:`.reference`: the task's reference states, torques and foot targets;
* :mod:`.controller`: NVC on it (:func:`make_legged_controller`);
* :mod:`.plant`, :mod:`.run`: a finer-integrator plant and the closed loop with pushes.
"""

from .controller import LeggedNVC, LeggedSettings, make_legged_controller
from .robots import LeggedRobot, load_legged, quadrupeds

__all__ = ["LeggedNVC", "LeggedRobot", "LeggedSettings", "load_legged", "make_legged_controller", "quadrupeds"]
