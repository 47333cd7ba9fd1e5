"""Peer implementations that run in their own interpreter (not imported by nvc_pin).

``crocoddyl_cartpole.py`` is a standalone script for a Python environment with Crocoddyl
(``benchmarks/crocoddyl_env.sh`` makes one: Crocoddyl 3.2.1 wheels need ``pin`` 4.0.0);
:mod:`nvc_pin.bench` runs it as a subprocess and reads its JSON.
"""

import os

#: path of the Crocoddyl cart-pole peer script
CROCODDYL_CARTPOLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "crocoddyl_cartpole.py")
