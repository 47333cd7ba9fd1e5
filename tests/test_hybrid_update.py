"""NVC's whole update on the biped's open rollout in one compiled call (``HybridSweeps.nvc_update``,
Algorithm I of ``algorithm_one.hpp``) against the Python loop over the same model: the same
decisions and plans along a closed loop on the hybrid plant, with touchdowns, under the default and
the options; the exact early rejection of candidates changes nothing but the work."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_native

from nvc_pin.control import NVC, NVCSettings
from nvc_pin.control.compiled_update import CompiledOpenUpdate
from nvc_pin.experiments.biped.loop import BipedLoop
from nvc_pin.experiments.biped.params import BipedParams
from nvc_pin.systems.biped import model as biped

#: the twins run the same compiled sweeps, cost and costate pass; the Python loop's eq. (8) is numpy's
#: (another order of the same sums), so plans agree to rounding, scaled by the step k^beta <= 1
PLAN_RTOL = 1e-12


def _loop(**changes) -> BipedLoop:
    require_native("hybrid_sweeps", "euler_sweeps")
    return BipedLoop(BipedParams(nvc=NVCSettings.biped(**changes)))


@pytest.mark.parametrize("changes", [{}, {"step_memory": True, "grow_ratio": 0.6},
                                     {"first_step": "interpolate", "iterate": "until_fit"}],
                         ids=["default", "step-memory", "interpolate-until-fit"])
def test_compiled_hybrid_update_takes_the_python_loops_decisions(changes):
    loop = _loop(**changes)
    fast = loop.make_controller()
    slow = NVC(loop.problem, loop.params.nvc.replace(backend="python"), u_min=fast.u_min, u_max=fast.u_max)
    assert isinstance(fast.compiled_update, CompiledOpenUpdate) and fast.backend == "compiled"
    assert slow.backend == "python"
    plant = loop.plant
    x = biped.standing_state()
    evaluations = touchdowns = 0
    for i in range(300):  # from rest, the first touchdown comes after about 2 s
        uf = fast(i * fast.dt, x)
        slow(i * slow.dt, x)
        a, b = fast.last_info, slow.last_info
        assert a.compiled and not b.compiled
        assert (a.iterations, a.backtracks, a.status, a.accepted, a.evaluations, a.beta0) == \
            (b.iterations, b.backtracks, b.status, b.accepted, b.evaluations, b.beta0), i
        assert a.J == pytest.approx(b.J, rel=1e-12) and a.J_default == pytest.approx(b.J_default, rel=1e-12)
        np.testing.assert_allclose(fast.plan, slow.plan, rtol=0, atol=PLAN_RTOL * (1 + np.abs(slow.plan).max()))
        evaluations += a.evaluations
        slow.recall_loop_memory(fast.loop_memory())
        x = plant.step(x, uf)
        touchdowns += len(plant.touchdowns())
    assert evaluations > 300 and touchdowns >= 1


def test_early_rejection_changes_only_the_work():
    """With and without the exact early rejection: bit for bit the same plans and decisions."""
    loop = _loop()
    on, off = loop.make_controller(), loop.make_controller()
    off.compiled_update.early_rejection = False
    assert on.compiled_update.early_rejection
    x = biped.standing_state()
    for i in range(100):
        u = on(i * on.dt, x)
        off(i * off.dt, x)
        a, b = on.last_info, off.last_info
        assert (a.iterations, a.backtracks, a.evaluations, a.J) == (b.iterations, b.backtracks, b.evaluations, b.J)
        assert np.array_equal(on.plan, off.plan)
        x = loop.plant.step(x, u)


def test_the_compiled_hybrid_update_is_three_python_calls_deep(monkeypatch):
    import sys

    from nvc_pin.dynamics.hybrid.discretization import HybridDiscretization

    chains: list[list[str]] = []

    class Spy:
        def __init__(self, real):
            self.real = real

        def nvc_update(self, *args):
            chain, f = [], sys._getframe(1)
            while f is not None and f.f_code.co_name != "test_the_compiled_hybrid_update_is_three_python_calls_deep":
                chain.append(f.f_code.co_qualname)
                f = f.f_back
            chains.append(chain[::-1])
            return self.real.nvc_update(*args)

    real = HybridDiscretization.open_update.fget
    monkeypatch.setattr(HybridDiscretization, "open_update",
                        property(lambda self: None if real(self) is None else Spy(real(self))))
    ctl = _loop().make_controller()
    x = biped.standing_state()
    ctl(0.0, x)
    ctl(ctl.dt, x)
    assert chains == [["RecedingHorizonController.__call__", "NVC.improve", "CompiledOpenUpdate.__call__"]] * 2


def test_the_compiled_hybrid_update_refuses_another_actuation():
    loop = _loop()
    ctl = loop.make_controller()
    hs = loop.problem.discretization.open_update
    V = np.zeros((loop.problem.N, 2))
    other = loop.problem.discretization.native.FeedbackNvcSettings({
        **_settings_dict(ctl), "B": np.ones((5, 2))})
    with pytest.raises(ValueError, match="B must be this model's"):
        hs.nvc_update(biped.standing_state(), V, other, loop.problem.cost_model.native_state_cost_args(), 0, 1.0,
                      True, np.empty_like(V))


def _settings_dict(ctl: NVC) -> dict:
    s = ctl.settings
    return {"B": ctl.problem.discretization.B, "lo": ctl.u_min, "hi": ctl.u_max, "dt": ctl.dt, "R_inv": ctl.R_inv,
            "gamma": s.gamma, "k": s.k, "max_backtracks": s.max_backtracks, "dJ_min": s.dJ_min,
            "iterations": s.iterations, "converged_tol": s.converged_tol, "until_fit": False,
            "fit_ratio": s.fit_ratio, "step_memory": False, "grow_ratio": s.grow_ratio, "interpolate": False}
