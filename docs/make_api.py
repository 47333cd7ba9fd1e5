"""Build the HTML API reference of nvc_pin with pdoc: ``python docs/make_api.py [--out docs/api]``.

Documents every module of the package (``pdoc nvc_pin`` alone shows only the names of
``nvc_pin.__all__``), with the docstrings' ``.. math::`` rendered. Any warning pdoc raises (a
module that does not import, a broken reference) fails the build, so CI keeps the reference clean.
Needs the docs extra: ``pip install -e ".[docs]"``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import typing
import warnings
from pathlib import Path

#: packages left out: the benchmark's glue to Crocoddyl, whose script runs in another interpreter
SKIP: tuple[str, ...] = ()


def modules() -> list[str]:
    """Every module of the package but :data:`SKIP` and ``__main__`` ones (pdoc alone documents only
    the submodules that a package's ``__all__`` names)."""
    import nvc_pin

    names = ["nvc_pin"] + [m.name for m in pkgutil.walk_packages(nvc_pin.__path__, "nvc_pin.")]
    return [n for n in names if not n.startswith(SKIP) and not n.endswith("__main__")]


def resolve_namedtuple_annotations(names: list[str]) -> None:
    """Give each NamedTuple's generated ``__new__`` the resolved field types: with postponed
    annotations they are strings that pdoc cannot evaluate where ``collections`` made ``__new__``."""
    for name in names:
        for obj in vars(importlib.import_module(name)).values():
            if isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields"):
                try:
                    hints = typing.get_type_hints(obj)
                except Exception:  # leave it to pdoc, which will say what it cannot resolve
                    continue
                new = obj.__new__
                new.__annotations__ = {k: hints.get(k, v) for k, v in getattr(new, "__annotations__", {}).items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs/api", help="output folder (default docs/api)")
    args = ap.parse_args(argv)
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="google", math=True, search=True, show_source=False)
    names = modules()
    resolve_namedtuple_annotations(names)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*names, *[f"!{n}*" for n in SKIP], output_directory=Path(args.out))
    # a module listed here that a package's __all__ also names is added once: not a problem
    problems = [w for w in caught if not issubclass(w.category, DeprecationWarning)
                and "has already been added" not in str(w.message)]
    for w in problems:
        print(f"pdoc: {w.category.__name__}: {w.message}", file=sys.stderr)
    pages = len(list(Path(args.out).rglob("*.html")))
    print(f"API reference: {pages} pages in {args.out}" + (f", {len(problems)} warnings" if problems else ""))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
