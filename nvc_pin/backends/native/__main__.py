"""``python -m nvc_pin.backends.native [--jobs J] [--require] [MODULE ...]``: compile the native modules now.

Without this, each module is compiled on its first use. Compiles every module (or the named
ones) that the cache does not hold, ``J`` compilers at a time, as children of this process (Ctrl-C
stops them all, and nothing half-written is left); prints one line per module as it is ready (and
the compiler's last lines for a failed build), and a progress line every few seconds while the
compilers run. Exit status:

* 0: every module loads; or some do not because this machine has no compiler or headers, or
  ``NVC_PIN_NATIVE=0`` turns them off (nvc_pin then runs its pure-Python paths);
* 1: a module failed to build or load although the compiler and headers are there (a bug),
  or, with ``--require`` (CI), any module is not loaded, whatever the reason;
* 2: a module name that is not one of :func:`~nvc_pin.backends.native.module_names`.
"""

from __future__ import annotations

import argparse
import os
import sys

from . import FAILED, OK, build_missing, enabled, load, module_names, status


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nvc_pin.backends.native", description=__doc__.split("\n")[0])
    ap.add_argument("modules", nargs="*", metavar="MODULE",
                    help=f"the modules to compile (default: all of {', '.join(module_names())})")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel compilers (default: cores)")
    ap.add_argument("--require", action="store_true",
                    help="exit 1 unless every module loads (CI: a missing compiler is an error too)")
    args = ap.parse_args(argv)
    unknown = [n for n in args.modules if n not in module_names()]
    if unknown:
        ap.error(f"no module {', '.join(map(repr, unknown))}; valid: {', '.join(module_names())}")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected a positive number of compilers")
    names = args.modules or module_names()
    statuses: dict[str, dict] = {}

    def report(name: str) -> None:
        load(name)
        statuses[name] = status(name)
        print(_line(name, statuses[name]), flush=True)

    if enabled():
        try:
            build_missing(names, args.jobs, on_done=report)
        except KeyboardInterrupt:
            print("nvc_pin.backends.native: interrupted (the compilers were stopped; nothing half-built is left)",
                  file=sys.stderr)
            return 130
    for name in names:
        if name not in statuses:  # in the cache already, or not buildable here
            report(name)
    code = exit_status(statuses, args.require)
    if code:
        print("nvc_pin.backends.native: not every module was built (see above)", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
