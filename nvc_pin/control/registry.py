"""Controllers by name: ``make_controller("nvc" | "sac" | "gd" | "cg" | "ilqr" | "ilqr-unlimited", problem)``."""

from __future__ import annotations

from collections.abc import Callable

from ..exceptions import InvalidParameter
from ..ocp.problem import ControlProblem
from .base import RecedingHorizonController


def _nvc(problem, **kw):
    from .nvc import NVC

    return NVC(problem, **kw)


def _sac(problem, **kw):
    from .baselines.sac import SAC

    return SAC(problem, **kw)


def _gd(problem, **kw):
    from .baselines.gradient import GradientDescent

    return GradientDescent(problem, **kw)


def _cg(problem, **kw):
    from .baselines.gradient import ConjugateGradient

    return ConjugateGradient(problem, **kw)


def _ilqr(problem, **kw):
    from .baselines.ilqr import ILQR

    return ILQR(problem, mode="limited", **kw)


def _ilqr_unlimited(problem, **kw):
    from .baselines.ilqr import ILQR

    return ILQR(problem, mode="unlimited", **kw)


CONTROLLERS: dict[str, Callable[..., RecedingHorizonController]] = {
    "nvc": _nvc,
    "sac": _sac,
    "gd": _gd,
    "cg": _cg,
    "ilqr": _ilqr,
    "ilqr-unlimited": _ilqr_unlimited,
}


def controller_names() -> list[str]:
    """The valid controller names."""
    return list(CONTROLLERS)


def make_controller(name: str, problem: ControlProblem, **params) -> RecedingHorizonController:
    """A controller on ``problem``; ``params`` go to its constructor.

    Raises:
        InvalidParameter: ``name`` is not one of :func:`controller_names`.
    """
    try:
        factory = CONTROLLERS[name]
    except (KeyError, TypeError):
        raise InvalidParameter("controller", name, f"one of {', '.join(CONTROLLERS)}") from None
    return factory(problem, **params)
