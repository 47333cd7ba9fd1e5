"""``python -m nvc_pin.backends.native [--jobs J] [--require]``: compile every native module now (in parallel).

Without this, each module is compiled on its first use. Prints one line per module (and the
compiler's last lines for a failed build), and a progress line every few seconds while the
compilers run. Exit status:

* 0: every module loads; or some do not because this machine has no compiler or headers, or
  ``NVC_PIN_NATIVE=0`` turns them off (nvc_pin then runs its pure-Python paths);
* 1: a module failed to build or load although the compiler and headers are there (a bug),
  or, with ``--require`` (CI), any module is not loaded, whatever the reason.

``--background`` is the background build that a first use starts (see :mod:`nvc_pin.backends.native`):
it compiles the missing modules one after the other, at lower priority, and logs one line each.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from . import FAILED, OK, PROGRESS_EVERY, background_build, load, module_names, status
from .progress import BUILD_SECONDS, Progress, minutes


def _quiet_worker() -> None:
    """A pool worker reports through its parent, not with progress lines of its own."""
    Progress.quiet = True
    os.environ["NVC_PIN_BUILD"] = "wait"  # compile here, never hand a module to a background build


def _build(name: str) -> tuple[str, dict]:
    load(name)
    return name, status(name)


def _line(name: str, st: dict) -> str:
    """One module's report line, the compiler's output after a failed build."""
    line = f"{name}: {'ok' if st['available'] else 'not built'} [{st['kind']}] ({st['reason']})"
    if st.get("log"):
        line += "\n    " + st["log"].replace("\n", "\n    ")
    return line


def exit_status(statuses: dict[str, dict], require: bool) -> int:
    """0 or 1 from each module's :func:`~nvc_pin.backends.native.status` (module docstring)."""
    kinds = {st["kind"] for st in statuses.values()}
    if FAILED in kinds or (require and kinds != {OK}):
        return 1
    return 0


def _estimate(names) -> str:
    """The longest of the modules' build estimates (:data:`BUILD_SECONDS`), as text."""
    return minutes(max(BUILD_SECONDS.get(n, 90) for n in names))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nvc_pin.backends.native", description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel compilers (default: cores)")
    ap.add_argument("--require", action="store_true",
                    help="exit 1 unless every module loads (CI: a missing compiler is an error too)")
    ap.add_argument("--background", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.background:
        return 1 if background_build() else 0
    names = module_names()
    statuses = {}
    start = time.monotonic()
    workers = max(1, min(args.jobs, len(names)))
    with ProcessPoolExecutor(max_workers=workers, initializer=_quiet_worker) as pool:
        pending = {pool.submit(_build, name): name for name in names}
        while pending:
            done, _ = wait(pending, timeout=PROGRESS_EVERY, return_when=FIRST_COMPLETED)
            for future in done:
                name, st = future.result()
                del pending[future]
                statuses[name] = st
                print(_line(name, st), flush=True)
            if pending and not done:
                print(f"nvc_pin.backends.native: building {', '.join(sorted(pending.values()))} ({time.monotonic() - start:.0f} s; "
                      f"{workers} at a time, about {_estimate(pending.values())} on an idle core)", file=sys.stderr,
                      flush=True)
    code = exit_status(statuses, args.require)
    if code:
        print("nvc_pin.backends.native: not every module was built (see above)", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
