#!/usr/bin/env python3
"""Crocoddyl peer benchmark (the script lives in ``nvc_pin/peers/crocoddyl_cartpole.py``).

Run in the Crocoddyl venv: ``/work/venv-croc/bin/python benchmarks/peer_crocoddyl.py --help``.
Importing this module gives the peer's functions (``build_problem``, ``closed_loop``, ...).
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "nvc_pin", "peers"))
from crocoddyl_cartpole import *  # noqa: E402,F401,F403
from crocoddyl_cartpole import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
