"""Derivative checks a user can run on any robot: :func:`check_derivatives`.

Every derivative nvc_pin computes (ABA's, the discretizations' ``F_x`` and ``F_u``, ``dJ/dU``, the
costates, the pre-stabilised rollout's gradient, the biped's steps and gradients through impacts,
the quadrupeds' contact dynamics, touchdown impulses, scheduled steps and trot gradients)
against central finite differences on the manifold, each entry with a tolerance set by the
differences' own truncation and rounding floor. The modules, one idea each:

* :mod:`.fd`: central differences at two step sizes, the measured noise and the tolerance;
* :mod:`.steps`, :mod:`.gradients`, :mod:`.feedback`, :mod:`.hybrid`, :mod:`.legged`: the quantities;
* :mod:`.report`: the typed result (:class:`DerivativeReport`, :class:`DerivativeRow`);
* :mod:`.robots`, :mod:`.samples`, :mod:`.names`: what is checked, at which points, named how;
* :mod:`.check`: :func:`check_derivatives`, which runs them all.
"""

from .check import check_derivatives
from .report import DerivativeReport, DerivativeRow

__all__ = ["DerivativeReport", "DerivativeRow", "check_derivatives"]
