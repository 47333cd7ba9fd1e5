"""Repository tooling that the installed package does not ship: run from the repository's root
(``python -m tools.report ...``)."""
