"""Hybrid (legged) systems: stance contact, touchdown guard, plastic impact, relabelling,
event location inside a step, and a discretization whose Jacobian is exact through impacts.

Data flow: :class:`StanceDynamics` (contact.py) -> :class:`EulerFlow` / :class:`RK4Flow`
(flow.py) -> :class:`FootGuard` (guard.py) + :func:`locate_crossing` (events.py) ->
:class:`PlasticImpact` (impact.py) + :class:`Relabelling` (relabel.py), bundled by
:class:`LeggedHybridSystem` (system.py) -> :class:`HybridDiscretization` (discretization.py).
"""

from .contact import StanceDynamics, frame_id, point_contact
from .discretization import HybridDiscretization
from .events import locate_crossing
from .flow import EulerFlow, RK4Flow
from .guard import FootGuard
from .impact import PlasticImpact
from .relabel import Relabelling
from .system import LeggedHybridSystem

__all__ = [
    "EulerFlow",
    "FootGuard",
    "HybridDiscretization",
    "LeggedHybridSystem",
    "PlasticImpact",
    "RK4Flow",
    "Relabelling",
    "StanceDynamics",
    "frame_id",
    "locate_crossing",
    "point_contact",
]
