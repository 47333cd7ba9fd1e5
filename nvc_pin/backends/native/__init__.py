"""Optional compiled hot loops, built on first use.

Each ``<name>.cpp`` in this folder is one Boost.Python module ``_nvc_<name>``:
``euler_sweeps`` holds the semi-implicit Euler rollout and derivative sweep, which call
Pinocchio's C++ algorithms directly instead of one Python call per step (~10x faster on the
cart-pole); ``codegen`` writes C for one model's Euler step (:mod:`nvc_pin.backends.generated`, with
CppADCodeGen from ``cmeel-cppadcodegen``). A source is compiled once per Pinocchio version and
Python, against the headers the ``pin`` wheel ships (plus ``cmeel-eigen``), into ``$NVC_PIN_CACHE`` (default
``~/.cache/nvc_pin``). If anything is missing or the build fails, :func:`load` returns
``None`` and nvc_pin uses its pure-Python path, which computes the same numbers;
:func:`status` says which of the two happened (its ``kind``).

First use: a module that is not in the cache is compiled when a caller asks for it, in the
foreground, with a progress line on stderr every few seconds (each module takes one to three
minutes of one core; :func:`load_together` and ``python -m nvc_pin.backends.native`` compile
several at the same time). The compilers are children of the calling process, in its process
group: Ctrl-C stops them with it, and on KeyboardInterrupt, SIGTERM or any exception they are
killed and reaped, and nothing half-written is left in the cache (the next use compiles anew).
No process of nvc_pin outlives the call that started it.

The pieces: :mod:`.toolchain` (compiler, headers, the compiler's command), :mod:`.cache_paths` (where
the modules are kept, their keys and locks), :mod:`.build` (the missing modules compiled, once
across processes), :mod:`.children` (the compilers as child processes that are never left
running), :mod:`.progress` (the progress line) and :mod:`.errors`; this module loads a module and
says why one is not there (:func:`status`).

Environment:

* ``NVC_PIN_NATIVE=0`` disables every module (the pure-Python path, on purpose).
* ``NVC_PIN_CACHE``: where the compiled modules are kept.
* ``NVC_PIN_BUILD``: accepted for compatibility; ``wait`` is what always happens now (every module
  is compiled in the foreground when first asked for), any other value is warned about.
* ``CXX``: the C++ compiler (default ``g++``).
* ``NVC_PIN_NATIVE_BUILD_FAIL=1`` makes every build fail in the compiler, as a broken source
  would (to check that a failed build is reported: ``python -m nvc_pin.backends.native --require``
  then exits 1). Modules already in the cache still load.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache

from .build import build_missing, built
from .errors import MissingToolchain, NativeBuildError
from .progress import BUILD_SECONDS, PROGRESS_EVERY
from .toolchain import DEFINES, EXTRA_ARGS, HERE, compiler, missing_toolchain, module_names

__all__ = [
    "BUILD_SECONDS", "DEFINES", "DISABLED", "EXTRA_ARGS", "FAILED", "HERE", "NOT_LOADED", "NO_TOOLCHAIN", "OK",
    "PROGRESS_EVERY", "MissingToolchain", "NativeBuildError", "compiler", "enabled", "load", "load_together",
    "missing_toolchain", "module_names", "status",
]

#: :func:`status` ``kind`` values
OK = "ok"  # loaded: the compiled path runs
DISABLED = "disabled"  # NVC_PIN_NATIVE=0: the pure-Python path, on purpose
NO_TOOLCHAIN = "no toolchain"  # no compiler or headers on this machine: the pure-Python path
FAILED = "failed"  # compiler and headers are there, yet the build or the import failed: a bug
NOT_LOADED = "not loaded"  # not asked for yet

_status: dict[str, dict] = {}


def status(name: str = "euler_sweeps") -> dict:
    """Whether the native module ``name`` is in use, and why not.

    Returns:
        ``{"available": bool, "kind": OK | DISABLED | NO_TOOLCHAIN | FAILED | NOT_LOADED,
        "reason": str, "path": str | None, "log": str}`` (``log``: the compiler's last lines
        after a failed build, else empty).
    """
    default = {"available": False, "kind": NOT_LOADED, "reason": "not loaded yet", "path": None, "log": ""}
    return dict(_status.get(name, default))


def enabled() -> bool:
    """``False`` when ``NVC_PIN_NATIVE=0`` turns every compiled module off."""
    return os.environ.get("NVC_PIN_NATIVE", "1") != "0"


def load_together(names, jobs: int | None = None) -> list:
    """:func:`load` of each name, the missing ones compiled at the same time: ``jobs`` compilers
    (default one per core; each ``g++`` takes about 3 GB), the next one started as one ends; the
    first use of the generated step needs two modules. Ctrl-C stops every compiler (module docstring)."""
    names = list(names)
    if enabled():
        buildable = [n for n in names if os.path.isfile(os.path.join(HERE, f"{n}.cpp"))]
        build_missing(buildable, jobs or os.cpu_count() or 1)
    return [load(n) for n in names]


@cache
def load(name: str = "euler_sweeps"):
    """The compiled module ``_nvc_<name>`` from ``<name>.cpp``, or ``None`` (see
    :func:`status` for the reason)."""
    st = _status.setdefault(name, status(name))
    if not enabled():
        st.update(kind=DISABLED, reason="disabled by NVC_PIN_NATIVE=0")
        return None
    source = os.path.join(HERE, f"{name}.cpp")
    if not os.path.isfile(source):
        st.update(kind=FAILED, reason=f"no source {name}.cpp in {HERE}")
        return None
    try:
        target = built(name)
        spec = importlib.util.spec_from_file_location(f"_nvc_{name}", target)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except MissingToolchain as exc:
        st.update(kind=NO_TOOLCHAIN, reason=exc.reason)
        return None
    except NativeBuildError as exc:
        st.update(kind=FAILED, reason=str(exc), log=exc.stderr)
        return None
    except Exception as exc:  # any other failure (an import error): keep the pure-Python path
        st.update(kind=FAILED, reason=f"{type(exc).__name__}: {exc}")
        return None
    st.update(available=True, kind=OK, reason="ok", path=target)
    return module
