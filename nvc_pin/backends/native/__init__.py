"""Optional compiled hot loops, built when nvc_pin is installed.

Each module ``_nvc_<name>`` is one Boost.Python extension: ``euler_sweeps`` holds the semi-implicit
Euler rollout and derivative sweep, which call Pinocchio's C++ algorithms directly instead of one
Python call per step (~10x faster on the cart-pole); ``ilqr_passes`` the iLQR baseline's passes;
``hybrid_sweeps`` the legged (hybrid) rollouts; ``legged_steps`` the quadrupeds' contact-scheduled
rollouts and step Jacobians (:mod:`nvc_pin.systems.legged.compiled`); ``codegen`` writes C for one model's Euler step
(:mod:`nvc_pin.backends.generated`, with CppADCodeGen). ``pip install`` compiles them (``setup.py``,
the sources and commands in :mod:`.toolchain`) against the ``pin`` it installs, and writes which
were built, and against which ``pin``, to ``_build_info.json`` beside them.

:func:`load` returns a module, or ``None`` when it is not there, and :func:`status` says why (its
``kind``): turned off, installed without a compiler, failed to compile at install, or built against
another ``pin`` than the one installed now (checked when nvc_pin is imported, with a warning that
says how to rebuild). nvc_pin then runs its pure-Python path, which computes the same numbers.
Nothing is compiled here at run time.

Environment: ``NVC_PIN_NATIVE=0`` disables every module (the pure-Python path, on purpose).
"""

from __future__ import annotations

import ctypes
import importlib
import json
import os
import sys
import warnings
from functools import cache

from .toolchain import HERE, module_names

__all__ = ["BUILT_AGAINST_OTHER_PIN", "DISABLED", "FAILED", "NOT_BUILT", "NO_TOOLCHAIN", "NOT_LOADED", "OK",
           "build_info", "check_build", "enabled", "load", "load_together", "module_names", "rebuild_hint", "status"]

#: :func:`status` ``kind`` values
OK = "ok"  # loaded: the compiled path runs
DISABLED = "disabled"  # NVC_PIN_NATIVE=0: the pure-Python path, on purpose
NO_TOOLCHAIN = "no toolchain"  # installed where no compiler or headers were: the pure-Python path
NOT_BUILT = "not built"  # nvc_pin's build did not run (a source tree used without installing it)
BUILT_AGAINST_OTHER_PIN = "built against another pin"  # pin changed since the install: rebuild
FAILED = "failed"  # the compiler was there, yet the module did not compile or does not import: a bug
NOT_LOADED = "not loaded"  # not asked for yet

#: the file the build writes beside the modules (setup.py)
BUILD_INFO = os.path.join(HERE, "_build_info.json")

_status: dict[str, dict] = {}


def rebuild_hint() -> str:
    """How to rebuild the modules against the ``pin`` installed now."""
    return ('rebuild them against it: pip install "setuptools>=77" && pip install --no-build-isolation '
            "--force-reinstall --no-deps nvc_pin, or in a clone of the repository pip install --no-build-isolation -e .")


def build_info() -> dict | None:
    """What the install built (``_build_info.json``: ``pin``, ``python``, ``built``, ``failed``,
    ``reason``), or ``None`` when no build ran."""
    try:
        with open(BUILD_INFO, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


@cache
def check_build() -> str | None:
    """Why the installed modules cannot be used with this ``pin`` and Python, or ``None``.

    Warns once (a :class:`UserWarning` naming both versions and how to rebuild) when they were built
    against another ``pin`` or Python than the ones running now.
    """
    info = build_info()
    if info is None or not info.get("built"):
        return None
    import pinocchio

    if info.get("pin") != pinocchio.__version__ or info.get("python") != sys.version:
        why = (f"nvc_pin's compiled modules were built against pin {info.get('pin')} on Python "
               f"{str(info.get('python')).split()[0]}, but pin {pinocchio.__version__} on Python "
               f"{sys.version.split()[0]} is installed: nvc_pin runs its pure-Python path; {rebuild_hint()}")
        warnings.warn(why, UserWarning, stacklevel=2)
        return why
    return None


def status(name: str = "euler_sweeps") -> dict:
    """Whether the native module ``name`` is in use, and why not.

    Returns:
        ``{"available": bool, "kind": OK | DISABLED | NO_TOOLCHAIN | NOT_BUILT | BUILT_AGAINST_OTHER_PIN |
        FAILED | NOT_LOADED, "reason": str, "path": str | None}``.
    """
    default = {"available": False, "kind": NOT_LOADED, "reason": "not loaded yet", "path": None}
    return dict(_status.get(name, default))


def enabled() -> bool:
    """``False`` when ``NVC_PIN_NATIVE=0`` turns every compiled module off."""
    return os.environ.get("NVC_PIN_NATIVE", "1") != "0"


def load_together(names) -> list:
    """:func:`load` of each of ``names``."""
    return [load(n) for n in names]


def _why_absent(name: str) -> tuple[str, str]:
    """``(kind, reason)`` for a module that the install did not leave."""
    info = build_info()
    if info is None:
        return NOT_BUILT, ("nvc_pin's build did not run here (a source tree on the path without pip install); "
                           "build the modules with pip install --no-build-isolation -e .")
    if info.get("reason"):
        return NO_TOOLCHAIN, f"installed without the compiled modules: {info['reason']}"
    if name in info.get("failed", {}):
        return FAILED, f"did not build at install: {info['failed'][name]}"
    return NOT_BUILT, f"not built at install (built: {', '.join(info.get('built', [])) or 'none'})"


def _preload_cppad() -> None:
    """Load CppAD's library (which the code generator links) from the ``pin`` wheel's prefix, so that
    the modules resolve it by name whatever their rpath: an editable install's modules lie in the
    source tree, away from the environment's libraries. Pinocchio's own libraries are loaded by
    ``import pinocchio``, which :func:`load` does first. Done when this package is imported, so that a
    direct import of a module (an API documentation tool walking the package) finds it too."""
    try:
        from .toolchain import find_prefix

        path = os.path.join(find_prefix() or "", "lib", "libcppad_lib.so")
        if os.path.isfile(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    except Exception:  # noqa: BLE001 - without it only the code generator does not load, which load() reports
        pass


_preload_cppad()


@cache
def load(name: str = "euler_sweeps"):
    """The compiled module ``_nvc_<name>``, or ``None`` (see :func:`status` for the reason)."""
    st = _status.setdefault(name, status(name))
    if not enabled():
        st.update(kind=DISABLED, reason="disabled by NVC_PIN_NATIVE=0")
        return None
    if name not in module_names():
        st.update(kind=FAILED, reason=f"no native module {name!r}; valid: {', '.join(module_names())}")
        return None
    mismatch = check_build()
    if mismatch is not None:
        st.update(kind=BUILT_AGAINST_OTHER_PIN, reason=mismatch)
        return None
    try:
        import pinocchio  # noqa: F401  (loads libpinocchio_default, eigenpy and boost_python, which the modules need)

        module = importlib.import_module(f"{__name__}._nvc_{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}._nvc_{name}":
            st.update(kind=FAILED, reason=f"{type(exc).__name__}: {exc}")
            return None
        kind, reason = _why_absent(name)
        st.update(kind=kind, reason=reason)
        return None
    except Exception as exc:  # an import error of a built module (a missing symbol): keep the pure-Python path
        st.update(kind=FAILED, reason=f"{type(exc).__name__}: {exc}; {rebuild_hint()}")
        return None
    st.update(available=True, kind=OK, reason="ok", path=module.__file__)
    return module
