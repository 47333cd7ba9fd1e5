"""What the benchmarks beside Crocoddyl share: where they find the peer's interpreter (a venv of its
own: Crocoddyl 3.2 needs pin 4.0.0; ``bash benchmarks/crocoddyl_env.sh /work/venvs/croc`` makes one),
their heading and work folder, and one run of a peer script there."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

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


def start_bench(title: str, prefix: str, python_arg: str | None, workdir_arg: str | None) -> tuple[str | None, Path]:
    """``(peer interpreter or None, work folder)``, having printed the bench's heading ``title`` with the
    date, cores and load, and where the files go (a new ``prefix``-named temporary folder by default)."""
    python, note = crocoddyl_python(python_arg)
    workdir = Path(workdir_arg or tempfile.mkdtemp(prefix=prefix))
    workdir.mkdir(parents=True, exist_ok=True)
    print(f"# {title} ({time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f})")
    print(f"{note}; files in {workdir}")
    return python, workdir


def run_peer_script(cmd: list[str], out_path: Path) -> dict:
    """Run ``cmd`` (a peer script in its venv, writing ``out_path``) and read what it wrote.

    Raises:
        RuntimeError: the peer failed, or its checks did (its stderr is in the message).
    """
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    return json.loads(out_path.read_text())
