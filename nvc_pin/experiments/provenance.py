"""Where a result came from: the command, the date, the machine and the code, recorded in each JSON.

:func:`stamp` adds ``"provenance"`` to a result before it is written (the experiments'
:func:`~nvc_pin.experiments.common.write_json` and ``nvc-pin run ... --json`` do), and
the repository's results page (``python -m tools.report``, not part of the package) prints it above
each table::

    "provenance": {"command": "nvc-pin montecarlo cartpole --trials 50 --json mc.json",
                   "date": "2026-12-16T19:40:12+00:00",
                   "machine": {"cpu": "Intel(R) Xeon(R) ...", "cores": 2, "system": "Linux-6.1-x86_64",
                               "load_average": [1.02, 0.9, 0.7]},
                   "versions": {"nvc_pin": "0.1.0", "pinocchio": "4.1.0", "python": "3.11.7"},
                   "code_version": "a8638bf", "native": {"euler_sweeps": "ok", "codegen": "ok"}}

``native`` is the state of each compiled module in the writing process
(:func:`nvc_pin.backends.native.status`): ``"ok"`` where the compiled path ran, else why not.
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import sys


def command_line(argv: list[str] | None = None) -> str:
    """The command that runs this process, as a user would type it (``nvc-pin ...``,
    ``python -m nvc_pin.backends.native ...``, ``python SCRIPT ...``)."""
    argv = list(sys.argv if argv is None else argv)
    if not argv:
        return "python"
    first = argv[0]
    if os.path.basename(first) == "nvc-pin" or first.endswith(os.path.join("nvc_pin", "cli", "main.py")):
        head = "nvc-pin"
    elif os.path.basename(first) == "__main__.py":
        package = os.path.relpath(os.path.dirname(first), _package_parent()).replace(os.sep, ".")
        head = f"python -m {package}"
    else:
        rel = os.path.relpath(first) if os.path.isabs(first) else first
        head = f"python {rel if not rel.startswith('..') else first}"
    return " ".join([head, *(shlex.quote(a) for a in argv[1:])])


#: the folder of the nvc_pin package (this module is nvc_pin/experiments/provenance.py)
PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _package_parent() -> str:
    return os.path.dirname(PACKAGE_DIR)


def cpu_model() -> str:
    """The processor's name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The processor, its cores, the system and the load average now (1, 5, 15 min)."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "system": platform.platform(terse=True),
            "load_average": load}


def code_version() -> str:
    """``git describe --always --dirty`` of the source tree (``"unknown"`` outside a checkout,
    e.g. an installed wheel)."""
    here = PACKAGE_DIR
    if not os.path.exists(os.path.join(os.path.dirname(here), ".git")):
        return "unknown"
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=here, capture_output=True, text=True,
                             timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def _versions() -> dict:
    from .. import __version__

    out = {"nvc_pin": __version__, "python": platform.python_version()}
    try:
        import pinocchio

        out["pinocchio"] = pinocchio.__version__
    except ImportError:  # pragma: no cover - a dependency
        pass
    return out


def _native() -> dict:
    from ..backends import native

    return {name: native.status(name)["kind"] for name in native.module_names()
            if native.status(name)["kind"] != native.NOT_LOADED}


def record(command: str | None = None) -> dict:
    """The provenance of a result written now (see the module's example)."""
    return {
        "command": command_line() if command is None else command,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": machine(),
        "versions": _versions(),
        "code_version": code_version(),
        "native": _native(),
    }


def stamp(data: dict, command: str | None = None) -> dict:
    """``data`` with ``"provenance"`` (:func:`record`) unless it has one; changed in place, returned."""
    if "provenance" not in data:
        data["provenance"] = record(command)
        if "code_version" in data:
            data["provenance"]["code_version"] = data["code_version"]
    return data
