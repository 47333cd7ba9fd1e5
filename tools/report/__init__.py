"""``python -m tools.report docs/results --out docs/results.md [--readme README.md]``: the results page.

Reads every ``*.json`` of a folder, each one result that a command wrote with ``--json FILE``
(``nvc-pin run cartpole|biped``, ``nvc-pin urdf``, ``nvc-pin montecarlo``, ``nvc-pin figure
fig3|fig4a``, ``nvc-pin sweep``, ``nvc-pin biped-pushes``, ``nvc-pin bench cartpole|scaling``),
recognises its kind from its content (:func:`kind_of`) and writes one Markdown page: a section
per kind, a table per file, and above each table the command that wrote it, its date, the
machine and the code (the file's ``"provenance"``, :mod:`nvc_pin.experiments.provenance`). A file without
provenance says so. ``--readme`` also rewrites the block between ``<!-- results:begin -->`` and
``<!-- results:end -->`` of that file with two short tables (what the paper reports against what
was measured, and the speed), each row linking to its table on the page.

The modules, in the order of the data: :mod:`.results` (loading, kinds), :mod:`.format` (text of the
cells), :mod:`.cartpole_tables`, :mod:`.biped_tables`, :mod:`.other_tables` (the table and README row
of each kind), :mod:`.page` (the page), :mod:`.headlines` and :mod:`.readme` (the README's block),
:mod:`.command` (the command line).
"""

from .command import main
from .headlines import changes, headlines
from .page import RENDERERS, machine_text, provenance_text, render_page
from .readme import BEGIN, END, LABELS, PAPER, readme_block, update_readme
from .results import SECTIONS, Kind, Result, kind_of, load_results

__all__ = ["BEGIN", "END", "LABELS", "PAPER", "RENDERERS", "SECTIONS", "Kind", "Result", "changes", "headlines", "kind_of",
           "load_results", "machine_text", "main", "provenance_text", "readme_block", "render_page", "update_readme"]
