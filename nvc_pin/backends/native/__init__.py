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

First use: a module that is not in the cache is compiled when a caller asks for it, with a
progress line on stderr every few seconds (each module takes one to three minutes of one core).
The first build also starts one background process (``python -m nvc_pin.backends.native --background``,
its log in ``$NVC_PIN_CACHE/build.log``) that compiles the other missing modules one after the
other in :data:`BUILD_ORDER` (the first beside the foreground build, the others at lower priority),
so that they are ready, or nearly, when they are needed. A module
of :data:`ACCELERATORS` (the code generator) only makes faster something that runs without it:
while it is not built, :func:`load` returns ``None`` at once (``kind`` :data:`BUILDING`), the
caller's fallback runs, and a later process finds it built.

The pieces: :mod:`.toolchain` (compiler, headers, the compiler call), :mod:`.cache_paths` (where the
modules are kept, their keys and locks), :mod:`.build` (one module compiled once across
processes), :mod:`.background` (the background build), :mod:`.progress` (the progress line) and
:mod:`.errors`; this module loads a module and says why one is not there (:func:`status`).

Environment:

* ``NVC_PIN_NATIVE=0`` disables every module (the pure-Python path, on purpose).
* ``NVC_PIN_CACHE``: where the compiled modules are kept.
* ``NVC_PIN_BUILD=wait``: no background build; every module, the code generator too, is compiled
  in the foreground when first asked for (the tests set it, so that a test never runs a fallback
  because a build was still going on). Default ``background``.
* ``CXX``: the C++ compiler (default ``g++``).
* ``NVC_PIN_NATIVE_BUILD_FAIL=1`` makes every build fail in the compiler, as a broken source
  would (to check that a failed build is reported: ``python -m nvc_pin.backends.native --require``
  then exits 1). Modules already in the cache still load.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache

from .background import ACCELERATORS, BUILD_ORDER, background_build, background_builds
from .build import built
from .errors import BuildingInBackground, MissingToolchain, NativeBuildError
from .progress import BUILD_SECONDS, PROGRESS_EVERY, say
from .toolchain import DEFINES, EXTRA_ARGS, HERE, compiler, missing_toolchain, module_names

__all__ = [
    "ACCELERATORS", "BUILDING", "BUILD_ORDER", "BUILD_SECONDS", "DEFINES", "DISABLED", "EXTRA_ARGS", "FAILED", "HERE",
    "NOT_LOADED", "NO_TOOLCHAIN", "OK", "PROGRESS_EVERY", "BuildingInBackground", "MissingToolchain",
    "NativeBuildError", "background_build", "background_builds", "compiler", "enabled", "load", "load_together",
    "missing_toolchain", "module_names", "status",
]

#: :func:`status` ``kind`` values
OK = "ok"  # loaded: the compiled path runs
DISABLED = "disabled"  # NVC_PIN_NATIVE=0: the pure-Python path, on purpose
NO_TOOLCHAIN = "no toolchain"  # no compiler or headers on this machine: the pure-Python path
FAILED = "failed"  # compiler and headers are there, yet the build or the import failed: a bug
BUILDING = "building"  # an accelerator being compiled in the background: the fallback runs meanwhile
NOT_LOADED = "not loaded"  # not asked for yet

_status: dict[str, dict] = {}


def status(name: str = "euler_sweeps") -> dict:
    """Whether the native module ``name`` is in use, and why not.

    Returns:
        ``{"available": bool, "kind": OK | DISABLED | NO_TOOLCHAIN | FAILED | BUILDING | NOT_LOADED,
        "reason": str, "path": str | None, "log": str}`` (``log``: the compiler's last lines
        after a failed build, else empty).
    """
    default = {"available": False, "kind": NOT_LOADED, "reason": "not loaded yet", "path": None, "log": ""}
    return dict(_status.get(name, default))


def enabled() -> bool:
    """``False`` when ``NVC_PIN_NATIVE=0`` turns every compiled module off."""
    return os.environ.get("NVC_PIN_NATIVE", "1") != "0"


def load_together(names) -> list:
    """:func:`load` of each name, the missing ones compiled at the same time (one compiler
    process each: threads suffice); the first use of the generated step needs two modules.

    With background builds (the default), the accelerators among ``names`` are asked for after
    the others: a missing one is then left to the background build that the others started.
    """
    from concurrent.futures import ThreadPoolExecutor

    names = list(names)
    now = [n for n in names if not (background_builds() and n in ACCELERATORS)]
    with ThreadPoolExecutor(max_workers=max(1, len(now))) as pool:
        loaded = dict(zip(now, pool.map(load, now)))
    return [loaded[n] if n in loaded else load(n) for n in names]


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
    except BuildingInBackground as exc:
        st.update(kind=BUILDING, reason=str(exc))
        say(str(exc))
        return None
    except NativeBuildError as exc:
        st.update(kind=FAILED, reason=str(exc), log=exc.stderr)
        return None
    except Exception as exc:  # any other failure (an import error, a timeout): keep the pure-Python path
        st.update(kind=FAILED, reason=f"{type(exc).__name__}: {exc}")
        return None
    st.update(available=True, kind=OK, reason="ok", path=target)
    return module
