"""``python -m nvc_pin.native [--jobs J]``: compile every native module now (in parallel).

Without this, each module is compiled on its first use. Prints one line per module and
exits with status 1 if any could not be built (nvc_pin still works: it falls back to the
pure-Python paths).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
from concurrent.futures import ProcessPoolExecutor


def _build(name: str) -> tuple[str, dict]:
    from . import load, status

    load(name)
    return name, status(name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nvc_pin.native", description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel compilers (default: cores)")
    args = ap.parse_args(argv)
    here = os.path.dirname(os.path.abspath(__file__))
    names = sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(here, "*.cpp")))
    ok = True
    with ProcessPoolExecutor(max_workers=max(1, min(args.jobs, len(names)))) as pool:
        for name, st in pool.map(_build, names):
            ok &= bool(st["available"])
            print(f"{name}: {'ok' if st['available'] else 'not built'} ({st['reason']})", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
