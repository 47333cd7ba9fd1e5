"""Controllers' loop state: ``restore(snapshot())`` on a fresh controller continues a run bit for bit
(both runs in this process, so the same rounding), and a state that does not fit is refused with a
typed error, leaving the controller as it was."""

from __future__ import annotations

import numpy as np
import pytest

from nvc_pin.exceptions import InvalidParameter, NonFiniteError, ShapeError
from nvc_pin.sim.plants import make_plant
from nvc_pin.systems.cartpole import CartPoleParams, cartpole_controller, initial_state

#: (controller, Table II setting?) with the memory each carries between control steps
KINDS = [("nvc", False), ("nvc", True), ("ilqr", False), ("sac", True), ("gd", True), ("cg", True)]
MEMORY = {
    ("nvc", False): {"plan", "started", "beta_prev", "last_ratio", "feedback.Xbar", "feedback.K", "feedback.updates"},
    ("nvc", True): {"plan", "started", "beta_prev", "last_ratio"},
    ("ilqr", False): {"plan", "started", "mu"},
    ("sac", True): {"plan", "started", "action"},
    ("gd", True): {"plan", "started"},
    ("cg", True): {"plan", "started", "g_prev", "d_prev"},
}


def _controller(name: str, paper: bool):
    return cartpole_controller(name, CartPoleParams.paper() if paper else CartPoleParams())


def _steps(controller, plant, x, first: int, count: int):
    """``count`` closed-loop steps from step ``first``: the states after each."""
    out = []
    for i in range(first, first + count):
        x = plant.step(x, controller(i * controller.dt, x))
        out.append(x.copy())
    return out


@pytest.mark.parametrize("name, paper", KINDS)
def test_a_restored_controller_continues_the_run_bit_for_bit(name, paper):
    first = _controller(name, paper)
    plant = make_plant("rk4", first.problem.robot, first.dt)
    x = initial_state(first.problem.robot, 2.6)
    before = _steps(first, plant, x, 0, 25)
    snapshot, x_mid = first.snapshot(), before[-1]
    assert set(snapshot) == MEMORY[(name, paper)]
    after = _steps(first, plant, x_mid, 25, 25)
    second = _controller(name, paper)
    second.restore(snapshot)
    replay = _steps(second, plant, x_mid, 25, 25)
    assert all(np.array_equal(a, b) for a, b in zip(after, replay)), f"{name}: the replay left the run"
    # the snapshot is a copy (the first controller's later steps did not change it), and restoring
    # it on the used controller gives back every entry
    assert not np.array_equal(first.plan, snapshot["plan"])
    first.restore(snapshot)
    again = first.snapshot()
    assert again.keys() == snapshot.keys() and all(np.array_equal(again[k], snapshot[k]) for k in snapshot)


def test_snapshots_survive_npz(tmp_path):
    ctl = _controller("nvc", False)
    plant = make_plant("rk4", ctl.problem.robot, ctl.dt)
    _steps(ctl, plant, initial_state(ctl.problem.robot, 2.6), 0, 5)
    np.savez(tmp_path / "state.npz", **ctl.snapshot())
    fresh = _controller("nvc", False)
    with np.load(tmp_path / "state.npz") as saved:
        fresh.restore(dict(saved))
    assert all(np.array_equal(fresh.snapshot()[k], v) for k, v in ctl.snapshot().items())


def test_a_fresh_controller_has_no_nominal_and_restores_to_none():
    ctl = _controller("nvc", False)
    assert "feedback.Xbar" not in ctl.snapshot()
    plant = make_plant("rk4", ctl.problem.robot, ctl.dt)
    empty = ctl.snapshot()
    _steps(ctl, plant, initial_state(ctl.problem.robot, 2.6), 0, 3)
    assert ctl.feedback.Xbar is not None
    ctl.restore(empty)
    assert ctl.feedback.Xbar is None and not ctl.started


@pytest.mark.parametrize("change, error, fragment", [
    (lambda s: s.pop("plan"), InvalidParameter, "'plan'"),
    (lambda s: s.update(plan=np.zeros((3, 1))), ShapeError, r"expected \(200, 1\)"),
    (lambda s: s.update(plan=np.full((200, 1), np.nan)), NonFiniteError, "plan"),
    (lambda s: s.update(extra=np.zeros(2)), InvalidParameter, "extra"),
    (lambda s: s.update({"feedback.K": np.zeros((200, 1, 3))}), ShapeError, "FeedbackRollout state .K. has shape"),
    (lambda s: s.update({"feedback.gains": np.zeros(2)}), InvalidParameter, "gains"),
])
def test_a_state_that_does_not_fit_is_refused_and_changes_nothing(change, error, fragment):
    ctl = _controller("nvc", False)
    plant = make_plant("rk4", ctl.problem.robot, ctl.dt)
    _steps(ctl, plant, initial_state(ctl.problem.robot, 2.6), 0, 3)
    good = ctl.snapshot()
    bad = {k: v.copy() for k, v in good.items()}
    change(bad)
    with pytest.raises(error, match=fragment):
        ctl.restore(bad)
    now = ctl.snapshot()
    assert now.keys() == good.keys() and all(np.array_equal(now[k], good[k]) for k in good)


def test_sac_refuses_an_action_outside_the_plan():
    ctl = _controller("sac", True)
    state = ctl.snapshot()
    state["action"] = np.array([5.0, 500.0])
    with pytest.raises(InvalidParameter, match="start < end"):
        ctl.restore(state)


def _changed(key: str, value: np.ndarray) -> np.ndarray:
    """Another valid value of the loop-state entry ``key``."""
    if key == "started":
        return 1.0 - value
    if key in ("beta_prev", "feedback.updates"):
        return value + 3
    if key == "action":
        return np.array([1.0, 4.0])
    return 0.5 * value + 0.25


@pytest.mark.parametrize("name, paper", KINDS)
def test_every_entry_is_restored(name, paper):
    """Each entry changed to another valid value comes back from a fresh controller's snapshot."""
    ctl = _controller(name, paper)
    plant = make_plant("rk4", ctl.problem.robot, ctl.dt)
    _steps(ctl, plant, initial_state(ctl.problem.robot, 2.6), 0, 5)
    state = ctl.snapshot()
    if name == "sac":  # an action, active or not at this step
        state.setdefault("action", np.array([0.0, 2.0]))
    changed = {k: _changed(k, v) for k, v in state.items()}
    fresh = _controller(name, paper)
    fresh.restore(changed)
    got = fresh.snapshot()
    assert got.keys() == changed.keys()
    for key, value in changed.items():
        assert np.array_equal(got[key], value), key
