"""``python -m nvc_pin.backends.native [--require] [MODULE ...]``: which compiled modules load, and why not.

The modules are built when nvc_pin is installed (``pip install``; after editing a source:
``pip install --no-build-isolation -e .``). Prints one line per module and the build's record
(``_build_info.json``: the ``pin`` they were built against). Exit status:

* 0: every module loads; or some do not because the install had no compiler, or ``NVC_PIN_NATIVE=0``
  turns them off (nvc_pin then runs its pure-Python paths);
* 1: a module failed to build or load although the compiler was there (a bug), was built against
  another ``pin`` than the installed one, or, with ``--require`` (CI), any module is not loaded;
* 2: a module name that is not one of :func:`~nvc_pin.backends.native.module_names`.
"""

from __future__ import annotations

import argparse
import sys

from . import BUILT_AGAINST_OTHER_PIN, FAILED, NOT_BUILT, OK, build_info, load, module_names, status


def _line(name: str, st: dict) -> str:
    """One module's report line."""
    return f"{name}: {'ok' if st['available'] else 'not loaded'} [{st['kind']}] ({st['reason']})"


def exit_status(statuses: dict[str, dict], require: bool) -> int:
    """0 or 1 from each module's :func:`~nvc_pin.backends.native.status` (module docstring)."""
    kinds = {st["kind"] for st in statuses.values()}
    if kinds & {FAILED, BUILT_AGAINST_OTHER_PIN, NOT_BUILT} or (require and kinds != {OK}):
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nvc_pin.backends.native", description=__doc__.split("\n")[0])
    ap.add_argument("modules", nargs="*", metavar="MODULE",
                    help=f"the modules to check (default: all of {', '.join(module_names())})")
    ap.add_argument("--require", action="store_true",
                    help="exit 1 unless every module loads (CI: a missing compiler is an error too)")
    args = ap.parse_args(argv)
    unknown = [n for n in args.modules if n not in module_names()]
    if unknown:
        ap.error(f"no module {', '.join(map(repr, unknown))}; valid: {', '.join(module_names())}")
    statuses = {}
    for name in args.modules or module_names():
        load(name)
        statuses[name] = status(name)
        print(_line(name, statuses[name]), flush=True)
    info = build_info()
    if info is not None:
        print(f"built against pin {info.get('pin')} on Python {str(info.get('python')).split()[0]}")
    code = exit_status(statuses, args.require)
    if code:
        print("nvc_pin.backends.native: not every module loads (see above)", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
