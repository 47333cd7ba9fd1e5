"""Which implementation an object runs, chosen once when it is made: the ``backend`` keyword.

Every object with a compiled path (:class:`~nvc_pin.ocp.cost.QuadraticCost`,
:class:`~nvc_pin.dynamics.euler.SemiImplicitEuler`, the hybrid discretization,
:class:`~nvc_pin.control.feedback_rollout.FeedbackRollout`, :class:`~nvc_pin.control.baselines.ilqr.ILQR`,
:class:`~nvc_pin.control.nvc_settings.NVCSettings`, ...) takes ``backend``, one of :data:`BACKENDS`:

* ``"auto"`` (the default): the compiled modules (:mod:`nvc_pin.backends.native`) where they built,
  else the Python path, which computes the same numbers (to rounding, or bit for bit where the
  object says so);
* ``"python"``: the Python reference, whatever is compiled;
* ``"compiled"``: the compiled modules, or :class:`~nvc_pin.exceptions.NativeUnavailable` naming the
  object and the module that is missing (``python -m nvc_pin.backends.native`` tells why).

``NVC_PIN_NATIVE=0`` turns every compiled module off: ``"auto"`` then runs the Python path and
``"compiled"`` raises. :func:`check_backend` validates the keyword, :func:`compiled_module` and
:func:`compiled_modules` load what a backend asks for.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..exceptions import InvalidParameter, NativeUnavailable

__all__ = ["BACKENDS", "check_backend", "compiled_module", "compiled_modules"]

#: the values of every ``backend`` keyword (see the module)
BACKENDS = ("auto", "python", "compiled")


def check_backend(backend: object, owner: str = "") -> str:
    """``backend`` when it is one of :data:`BACKENDS`.

    Args:
        backend: the value given; owner: the object it configures, for the message (e.g. ``"ILQR"``).

    Raises:
        InvalidParameter: anything else (``True``, ``"native"``, ...), named ``"backend"``; the message
            lists the valid values.
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        where = f" for {owner}" if owner else ""
        raise InvalidParameter("backend", backend, f"one of {', '.join(map(repr, BACKENDS))}{where}")
    return backend


def compiled_modules(backend: str, owner: str, names: Sequence[str]) -> list:
    """The compiled modules ``names`` that ``backend`` runs on, in order.

    Args:
        backend: one of :data:`BACKENDS` (checked here).
        owner: the object that asks, named in the messages (e.g. ``"SemiImplicitEuler"``).
        names: the modules, as :func:`nvc_pin.backends.native.load` takes them (``"euler_sweeps"``, ...).

    Returns:
        ``"python"``: ``None`` for each name (nothing is loaded); ``"auto"``: each module, or ``None``
        where it did not build; ``"compiled"``: each module.

    Raises:
        InvalidParameter: a ``backend`` that is not one of :data:`BACKENDS`.
        NativeUnavailable: ``backend="compiled"`` and a module did not load; the message names
            ``owner``, the missing modules and why (:func:`~nvc_pin.backends.native.status`).
    """
    check_backend(backend, owner)
    if backend == "python":
        return [None] * len(names)
    from . import native

    modules = native.load_together(names)
    missing = [name for name, module in zip(names, modules) if module is None]
    if backend == "compiled" and missing:
        why = "; ".join(f"{name}: {native.status(name)['reason']}" for name in missing)
        raise NativeUnavailable(f"{owner} backend='compiled': the compiled module{'s' * (len(missing) > 1)} "
                                f"{' and '.join(missing)} did not load ({why}); python -m nvc_pin.backends.native "
                                "tells why")
    return modules


def compiled_module(backend: str, owner: str, name: str = "euler_sweeps"):
    """The one compiled module ``name`` that ``backend`` runs on, or ``None`` (see
    :func:`compiled_modules`, which this is for one name).

    Raises:
        InvalidParameter: a ``backend`` that is not one of :data:`BACKENDS`.
        NativeUnavailable: ``backend="compiled"`` and ``name`` did not load.
    """
    return compiled_modules(backend, owner, [name])[0]
