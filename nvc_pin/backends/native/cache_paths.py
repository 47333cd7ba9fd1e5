"""Where nvc_pin keeps what it compiles at run time: ``$NVC_PIN_CACHE`` (default ``~/.cache/nvc_pin``).

Only the generated step of a model (:mod:`nvc_pin.backends.generated`) is compiled at run time; the
native modules are built when nvc_pin is installed (``setup.py``).
"""

from __future__ import annotations

import os


def cache_dir() -> str:
    """``$NVC_PIN_CACHE``, default ``~/.cache/nvc_pin`` (created)."""
    path = os.environ.get("NVC_PIN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "nvc_pin"))
    os.makedirs(path, exist_ok=True)
    return path
