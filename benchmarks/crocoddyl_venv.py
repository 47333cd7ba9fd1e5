"""Where the benchmarks find the Crocoddyl peer's interpreter (a venv of its own: Crocoddyl 3.2 needs
pin 4.0.0; ``bash benchmarks/crocoddyl_env.sh /work/venvs/croc`` makes one)."""

from __future__ import annotations

import os

DEFAULT_CROC_PYTHON = "/work/venvs/croc/bin/python"


def crocoddyl_python(arg: str | None) -> tuple[str | None, str]:
    """The peer's interpreter and a note: ``--crocoddyl-python``, else the default venv if it exists."""
    if arg and not os.access(arg, os.X_OK):
        raise SystemExit(f"--crocoddyl-python {arg}: not an executable")
    python = arg or (DEFAULT_CROC_PYTHON if os.access(DEFAULT_CROC_PYTHON, os.X_OK) else None)
    if python is not None:
        return python, f"Crocoddyl peer: {python}"
    return None, (f"no Crocoddyl venv at {DEFAULT_CROC_PYTHON}: the Crocoddyl rows are skipped "
                  "(make one with `bash benchmarks/crocoddyl_env.sh /work/venvs/croc`, or pass --crocoddyl-python)")
