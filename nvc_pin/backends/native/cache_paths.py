"""Where the compiled modules are kept: ``$NVC_PIN_CACHE`` (default ``~/.cache/nvc_pin``).

A module's file is keyed by its source, the shared headers, Pinocchio's version and prefix
and the Python build (:func:`cache_key`), so that a changed source or a new Pinocchio is
compiled again and an unchanged one never is. Beside each target lies its lock file (one build
at a time across processes, an ``flock`` that ends with the process holding it).
"""

from __future__ import annotations

import fcntl
import glob
import hashlib
import os
import sys
import sysconfig

from .toolchain import HERE


def cache_dir() -> str:
    """``$NVC_PIN_CACHE``, default ``~/.cache/nvc_pin`` (created)."""
    path = os.environ.get("NVC_PIN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "nvc_pin"))
    os.makedirs(path, exist_ok=True)
    return path


def cache_key(source: str, prefix: str) -> str:
    """The build's key: the source, the shared headers, Pinocchio's version and prefix, Python."""
    import pinocchio

    digest = hashlib.sha256()
    for path in [source, *sorted(glob.glob(os.path.join(HERE, "*.hpp")))]:
        with open(path, "rb") as fh:
            digest.update(fh.read())
    digest.update(pinocchio.__version__.encode() + prefix.encode() + sys.version.encode())
    return digest.hexdigest()[:16]


def paths(name: str, prefix: str) -> tuple[str, str, str]:
    """``(source, target, lock)`` of module ``name``."""
    source = os.path.join(HERE, f"{name}.cpp")
    key, folder = cache_key(source, prefix), cache_dir()
    target = os.path.join(folder, f"_nvc_{name}_{key}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}")
    return source, target, os.path.join(folder, f"build_{name}_{key}.lock")


def try_lock(fh) -> bool:
    """Take the exclusive lock of the open file ``fh`` if no other process holds it."""
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True
