"""nvc_pin: the Needle Variation Controller for any robot Pinocchio can load.

The packages are the layers of the data flow: :mod:`~nvc_pin.model` (:class:`Robot`: URDF +
actuation + limits, the state manifold) -> :mod:`~nvc_pin.dynamics` (ABA and its derivatives, the
discretization ``x[k+1] = F(x[k], u[k])`` with exact ``F_x``, ``F_u``, hybrid systems;
:mod:`~nvc_pin.backends`: compiled and generated loops) -> :mod:`~nvc_pin.ocp` (cost,
:class:`ControlProblem`: discrete adjoint, mode insertion gradient) -> :mod:`~nvc_pin.control`
(:class:`NVC` and the baselines) -> :mod:`~nvc_pin.sim` (:func:`simulate`: the closed loop on a
:class:`Plant`: :class:`ModelPlant`, :class:`MujocoPlant`). :mod:`~nvc_pin.systems` holds the
paper's systems and :func:`reach_problem`, which chooses all of it from the model for an arm
driven to a joint posture; :mod:`~nvc_pin.experiments` the paper's figures; :mod:`~nvc_pin.viz`
and :mod:`~nvc_pin.cli` the viewer and the command line; :func:`check_derivatives`
(:mod:`~nvc_pin.checks`) checks every derivative against finite differences on any robot.
"""

from .backends import native as backends_native
from .checks import check_derivatives
from .control import NVC, NVCSettings, RecedingHorizonController, UpdateStatus
from .dynamics.discretization import RK4, SemiImplicitEuler, make_discretization
from .exceptions import NvcError
from .model.manifold import StateManifold
from .model.robot import Robot
from .ocp.cost import QuadraticCost
from .ocp.limit_wall import LimitWall
from .ocp.problem import ControlProblem
from .sim.closed_loop import simulate
from .sim.plants import ModelPlant, MujocoPlant, Plant
from .sim.result import SimulationResult
from .sim.status import RunStatus
from .systems.reach import reach_problem

backends_native.check_build()  # warns when pin changed since the compiled modules were built

__version__ = "0.1.0"

__all__ = [
    "NVC", "NVCSettings", "RK4", "ControlProblem", "LimitWall", "ModelPlant", "MujocoPlant", "NvcError", "Plant",
    "QuadraticCost",
    "RecedingHorizonController", "Robot", "RunStatus", "SemiImplicitEuler", "SimulationResult", "StateManifold",
    "UpdateStatus", "check_derivatives", "make_discretization", "reach_problem", "simulate",
]
