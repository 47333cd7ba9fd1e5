"""Where ``nvc-pin bench cartpole`` finds the Crocoddyl peer: ``benchmarks/peers/`` of the source repository.

The peer runs in another interpreter (Crocoddyl beside the Pinocchio it was built with). Everything
about it is repository tooling, not part of the installed package: the problem both sides solve
(``cartpole_contract.py``), the peer's script (``crocoddyl_cartpole.py``) and nvc_pin's side of it
(``cartpole_runner.py``: write the problem file, run the script, check that it solves our problem
on our plant). From a checkout (an editable install, or ``PYTHONPATH`` at the repository),
:func:`peer_runner` imports that runner; an installed wheel has no ``benchmarks/`` folder, and
:class:`~nvc_pin.exceptions.PeerNotFound` says so.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

from ...exceptions import PeerNotFound

#: ``benchmarks/peers/`` beside the package in a checkout (``<repo>/nvc_pin/experiments/bench/peer.py``)
PEERS_DIR = Path(__file__).resolve().parents[3] / "benchmarks" / "peers"
#: the runner's module name; its folder goes on ``sys.path``, where the peer's script finds the contract too
RUNNER = "cartpole_runner"


def peer_runner() -> ModuleType:
    """The module ``benchmarks/peers/cartpole_runner.py`` of this checkout (imported once).

    Raises:
        PeerNotFound: there is no such file beside the package (an installed wheel).
    """
    path = PEERS_DIR / f"{RUNNER}.py"
    if not path.is_file():
        raise PeerNotFound(path)
    if str(PEERS_DIR) not in sys.path:
        sys.path.insert(0, str(PEERS_DIR))
    return importlib.import_module(RUNNER)
