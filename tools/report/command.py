"""``python -m tools.report docs/results --out docs/results.md [--readme README.md]``: the results page.

Writes the page of every result of the folder (:func:`~tools.report.page.render_page`)
and, with ``--readme``, rewrites that file's results block
(:func:`~tools.report.readme.readme_block`), its links relative to the README.
"""

from __future__ import annotations

import argparse
import os

from .page import render_page
from .readme import readme_block, update_readme
from .results import load_results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.report", description=__doc__.split("\n")[0])
    ap.add_argument("folder", help="the folder of JSON files, e.g. docs/results")
    ap.add_argument("--out", default="docs/results.md", help="the page to write (default docs/results.md)")
    ap.add_argument("--readme", default=None, help="also rewrite the results block of this file (e.g. README.md)")
    args = ap.parse_args(argv)
    results = load_results(args.folder)
    source = os.path.normpath(args.folder)
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write(render_page(results, source))
    if args.readme:
        page = os.path.relpath(args.out, os.path.dirname(os.path.abspath(args.readme)))
        update_readme(args.readme, readme_block(results, page))
    print(f"tools.report: {len(results)} results -> {args.out}" + (f" and {args.readme}" if args.readme else ""))
    return 0
