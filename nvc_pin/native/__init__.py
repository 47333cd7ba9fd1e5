"""Optional compiled hot loops (``euler_sweeps.cpp``), built on first use.

The semi-implicit Euler rollout and derivative sweep call Pinocchio's C++ algorithms
directly instead of one Python call per step (~10x faster on the cart-pole). The source is
compiled once per Pinocchio version and Python, against the headers the ``pin`` wheel ships
(plus ``cmeel-eigen``), into ``$NVC_PIN_CACHE`` (default ``~/.cache/nvc_pin``). If anything
is missing or the build fails, :func:`load` returns ``None`` and nvc_pin uses its pure-Python
path, which computes bitwise the same numbers. ``NVC_PIN_NATIVE=0`` disables it.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import os
import subprocess
import sys
import sysconfig
from functools import lru_cache

SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "euler_sweeps.cpp")
#: Pinocchio's exported compile definitions (its CMake config): the joint variant needs them
DEFINES = [
    "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12", "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "NDEBUG",
]

_status = {"available": False, "reason": "not loaded yet", "path": None}


def status() -> dict:
    """Whether the native loops are in use, and why not."""
    return dict(_status)


def _prefix() -> str | None:
    import pinocchio

    path = os.path.abspath(pinocchio.__file__)
    while path != os.path.dirname(path):
        path = os.path.dirname(path)
        cand = os.path.join(path, "cmeel.prefix")
        if os.path.isdir(os.path.join(cand, "include", "pinocchio")):
            return cand
    return None


def _build(target: str, prefix: str) -> None:
    import numpy

    inc = sysconfig.get_paths()["include"]
    cmd = [
        os.environ.get("CXX", "g++"), "-O2", "-std=c++17", "-fPIC", "-shared", "-w",
        *[f"-D{d}" for d in DEFINES], SOURCE,
        f"-I{prefix}/include", f"-I{prefix}/include/eigen3", f"-I{inc}", f"-I{numpy.get_include()}",
        f"-L{prefix}/lib", "-lpinocchio_default", f"-lboost_python{sys.version_info.major}{sys.version_info.minor}",
        "-leigenpy", f"-Wl,-rpath,{prefix}/lib", "-o", target + ".tmp",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "compiler failed")
    os.replace(target + ".tmp", target)


@lru_cache(maxsize=1)
def load():
    """The compiled module, or ``None`` (see :func:`status` for the reason)."""
    if os.environ.get("NVC_PIN_NATIVE", "1") == "0":
        _status.update(reason="disabled by NVC_PIN_NATIVE=0")
        return None
    try:
        import pinocchio

        prefix = _prefix()
        if prefix is None:
            _status.update(reason="the pin wheel's headers (cmeel.prefix/include) were not found")
            return None
        if not os.path.isdir(os.path.join(prefix, "include", "eigen3")):
            _status.update(reason="Eigen headers missing: pip install cmeel-eigen")
            return None
        with open(SOURCE, "rb") as fh:
            key = hashlib.sha256(
                fh.read() + pinocchio.__version__.encode() + prefix.encode() + sys.version.encode()
            ).hexdigest()[:16]
        cache = os.environ.get("NVC_PIN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "nvc_pin"))
        os.makedirs(cache, exist_ok=True)
        suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
        target = os.path.join(cache, f"_nvc_native_{key}{suffix}")
        if not os.path.isfile(target):
            with open(os.path.join(cache, f"build_{key}.lock"), "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # one build at a time across processes
                if not os.path.isfile(target):
                    print("nvc_pin: compiling the native sweeps once (a few minutes)...", file=sys.stderr)
                    _build(target, prefix)
        spec = importlib.util.spec_from_file_location("_nvc_native", target)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _status.update(available=True, reason="ok", path=target)
        return module
    except Exception as exc:  # any failure: keep the pure-Python path
        _status.update(available=False, reason=f"{type(exc).__name__}: {exc}")
        return None
