"""Optional compiled hot loops, built on first use.

Each ``<name>.cpp`` in this folder is one Boost.Python module ``_nvc_<name>``:
``euler_sweeps`` holds the semi-implicit Euler rollout and derivative sweep, which call
Pinocchio's C++ algorithms directly instead of one Python call per step (~10x faster on the
cart-pole); ``codegen`` writes C for one model's Euler step (:mod:`nvc_pin.generated`, with
CppADCodeGen from ``cmeel-cppadcodegen``). A source is compiled once per Pinocchio version and
Python, against the headers the ``pin`` wheel ships (plus ``cmeel-eigen``), into ``$NVC_PIN_CACHE`` (default
``~/.cache/nvc_pin``). If anything is missing or the build fails, :func:`load` returns
``None`` and nvc_pin uses its pure-Python path, which computes the same numbers.
``NVC_PIN_NATIVE=0`` disables every module.
"""

from __future__ import annotations

import fcntl
import glob
import hashlib
import importlib.util
import os
import subprocess
import sys
import sysconfig
from functools import cache

HERE = os.path.dirname(os.path.abspath(__file__))
#: Pinocchio's exported compile definitions (its CMake config): the joint variant needs them
DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12", "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "NDEBUG",
]

#: extra compiler arguments per module: the code generator needs CppAD's library
#: (``cmeel-cppadcodegen``, which brings ``cmeel-cppad``) and is optimized less, to build faster
#: (its speed matters only when a model's code is generated, once per model)
EXTRA_ARGS = {"codegen": ["-O1", "-lcppad_lib"]}

_status: dict[str, dict] = {}


def status(name: str = "euler_sweeps") -> dict:
    """Whether the native module ``name`` is in use, and why not."""
    return dict(_status.get(name, {"available": False, "reason": "not loaded yet", "path": None}))


def _prefix() -> str | None:
    import pinocchio

    path = os.path.abspath(pinocchio.__file__)
    while path != os.path.dirname(path):
        path = os.path.dirname(path)
        cand = os.path.join(path, "cmeel.prefix")
        if os.path.isdir(os.path.join(cand, "include", "pinocchio")):
            return cand
    return None


def _build(source: str, target: str, prefix: str, extra: list[str] | None = None) -> None:
    import numpy

    inc = sysconfig.get_paths()["include"]
    cmd = [
        os.environ.get("CXX", "g++"), "-O2", "-std=c++17", "-fPIC", "-shared", "-w",
        *[f"-D{d}" for d in DEFINES], source,
        f"-I{HERE}", f"-I{prefix}/include", f"-I{prefix}/include/eigen3", f"-I{inc}", f"-I{numpy.get_include()}",
        f"-L{prefix}/lib", "-lpinocchio_default", f"-lboost_python{sys.version_info.major}{sys.version_info.minor}",
        "-leigenpy", *(extra or []), f"-Wl,-rpath,{prefix}/lib", "-o", target + ".tmp",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "compiler failed")
    os.replace(target + ".tmp", target)


def load_together(names) -> list:
    """:func:`load` of each name, the missing ones compiled at the same time (one compiler
    process each: threads suffice); the first use of the generated step needs two modules."""
    from concurrent.futures import ThreadPoolExecutor

    names = list(names)
    with ThreadPoolExecutor(max_workers=max(1, len(names))) as pool:
        return list(pool.map(load, names))


@cache
def load(name: str = "euler_sweeps"):
    """The compiled module ``_nvc_<name>`` from ``<name>.cpp``, or ``None`` (see
    :func:`status` for the reason)."""
    st = _status.setdefault(name, {"available": False, "reason": "not loaded yet", "path": None})
    if os.environ.get("NVC_PIN_NATIVE", "1") == "0":
        st.update(reason="disabled by NVC_PIN_NATIVE=0")
        return None
    source = os.path.join(HERE, f"{name}.cpp")
    if not os.path.isfile(source):
        st.update(reason=f"no source {name}.cpp in {HERE}")
        return None
    try:
        import pinocchio

        prefix = _prefix()
        if prefix is None:
            st.update(reason="the pin wheel's headers (cmeel.prefix/include) were not found")
            return None
        if not os.path.isdir(os.path.join(prefix, "include", "eigen3")):
            st.update(reason="Eigen headers missing: pip install cmeel-eigen")
            return None
        digest = hashlib.sha256()
        for path in [source, *sorted(glob.glob(os.path.join(HERE, "*.hpp")))]:  # the shared headers too
            with open(path, "rb") as fh:
                digest.update(fh.read())
        digest.update(pinocchio.__version__.encode() + prefix.encode() + sys.version.encode())
        key = digest.hexdigest()[:16]
        cache = os.environ.get("NVC_PIN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "nvc_pin"))
        os.makedirs(cache, exist_ok=True)
        suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
        target = os.path.join(cache, f"_nvc_{name}_{key}{suffix}")
        if not os.path.isfile(target):
            with open(os.path.join(cache, f"build_{name}_{key}.lock"), "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time across processes
                if not os.path.isfile(target):
                    print(f"nvc_pin: compiling {name}.cpp once (a few minutes)...", file=sys.stderr)
                    _build(source, target, prefix, EXTRA_ARGS.get(name))
        spec = importlib.util.spec_from_file_location(f"_nvc_{name}", target)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        st.update(available=True, reason="ok", path=target)
        return module
    except Exception as exc:  # any failure: keep the pure-Python path
        st.update(available=False, reason=f"{type(exc).__name__}: {exc}")
        return None
