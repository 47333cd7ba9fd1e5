"""What the Crocoddyl peer scripts share (run in the Crocoddyl venv, which cannot import nvc_pin):
the versions a result depends on, and the problem file nvc_pin's bench writes for them."""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path


def versions() -> dict:
    """Versions of Python and the binary packages this result depends on."""
    out = {"python": platform.python_version()}
    for pkg in ("crocoddyl", "libcrocoddyl", "pin", "libpinocchio", "eigenpy", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def read_problem(path: str, keys: tuple[str, ...]) -> dict:
    """The problem file at ``path``, with its ``keys`` checked.

    Raises:
        SystemExit: an unreadable file or missing keys (the message names them).
    """
    try:
        spec = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SystemExit(f"{path}: {exc}") from None
    missing = [k for k in keys if k not in spec]
    if missing:
        raise SystemExit(f"{path}: missing keys {missing}; a problem file has {list(keys)}")
    return spec
