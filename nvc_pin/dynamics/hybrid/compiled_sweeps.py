"""The compiled loops of a hybrid discretization: ``HybridSweeps`` of
``nvc_pin/backends/native/hybrid_sweeps.cpp``, made from a :class:`~nvc_pin.dynamics.hybrid.system.LeggedHybridSystem`.

It copies the system's contact models, settings, guard height and lead, and the relabelling; a
stance computed on a pinned chain (:attr:`~nvc_pin.dynamics.hybrid.contact.StanceDynamics.chain`,
the biped's :class:`~nvc_pin.systems.biped.pinned.PinnedStance`) runs there on the chain's generated
step and Jacobian when they compile, else on Pinocchio's ABA and its derivatives, from C++ too.
"""

from __future__ import annotations

import numpy as np

from ...backends.choice import compiled_module
from ...backends.generated import generated_step
from ...exceptions import NativeUnavailable
from ...model.robot import Robot
from .system import LeggedHybridSystem


def make_hybrid_sweeps(robot: Robot, system: LeggedHybridSystem, B: np.ndarray, dt: float, backend: str,
                       owner: str):
    """``(sweeps, kept)``: the compiled ``HybridSweeps`` for ``system`` at the step ``dt`` [s], and what
    it calls by address that must stay alive with it (the chain's generated step, or ``None``); or
    ``(None, None)`` when the module did not build or the model is not flat (the compiled path assumes
    ``q (+) dq = q + dq``).

    Raises:
        NativeUnavailable: ``backend="compiled"`` and a model that is not flat or a module that did not load.
    """
    model = robot.model
    if not (robot.is_flat and model.nq == model.nv):
        if backend == "compiled":
            raise NativeUnavailable(f"{owner} backend='compiled': the compiled hybrid sweeps need a flat model "
                                    f"(robot {robot.name!r} is not)")
        return None, None
    mod = compiled_module(backend, owner, "hybrid_sweeps")
    if mod is None:
        return None, None
    sd, guard, imp, rel = system.stance, system.guard, system.impact, system.relabel
    hs = mod.HybridSweeps(
        model, sd.cmodels[0], imp.cmodels[0], sd.settings, imp.settings, np.ascontiguousarray(B, dtype=float), dt,
        guard.swing_id, guard.stance_id, guard.ground_height, guard.min_lead, rel.perm_x.astype(float),
        rel.perm_dx.astype(float),
    )  # fmt: skip
    if guard.backward:
        hs.set_backward(True)
    gen = None
    if sd.chain is not None:
        gen = generated_step(sd.chain, True)
        hs.set_pinned(sd.chain, sd.leg, gen.step if gen else 0, (gen.jac or 0) if gen else 0)
    return hs, gen
