"""Gait initiation for the biped: a start-up plan chosen by predicting the walk on the controller's model.

NVC starts from a zero plan and changes it by one Algorithm I step per control period, so its
torques build up over the first ~0.5 s. From rest exactly balanced there is time for that (the
robot first swings its swing leg forward and leans the torso, then tips over its stance foot).
From a perturbed standing start it often is not: a start that already falls forward needs its
swing leg ahead at once, or the swing foot stays below the ground (a kneeless leg's toe passes
through the ground until the swing leg is ahead of the stance leg's angle, which the touchdown
guard allows) and the robot falls over it; converging Algorithm I on the first plan does not
help, since its optimum over ``T`` avoids touchdown altogether (right after a touchdown the
relabelled swing leg is far behind its target, which Table II's cost charges heavily).

The start-up plan here is a *kick*: the first ``duration`` [s] of the first plan set to constant
torques ``(u_s, u_m)`` [N m], the rest of the plan zero, after which NVC runs unchanged. Before
the first control step (the robot held at rest at ``x0``), each kick of :data:`DEFAULT_KICKS` is
tried in a closed-loop prediction on the controller's own hybrid model (NVC with the same
settings, the model's Euler step as plant) for up to ``seconds`` [s]: the first kick whose
prediction makes ``touchdowns`` steps without a fall, from ``x0`` and from ``x0`` with the stance
leg's rate ``+-margin``, is used; when none does, the one that stepped most and stayed up longest.
The first candidate is no kick (the paper's loop), so a start that walks as it is keeps the
paper's behaviour. A start that falls backward (its capture point behind the stance toe) is
caught either by a kick that turns the stance leg forward in time or, when the touchdown guard
counts backward steps (``backward=True``, :class:`~nvc_pin.dynamics.hybrid.guard.FootGuard`), by a
kick of :data:`BACKWARD_KICKS` that swings the swing leg back so that it lands behind the
stance foot (a backward step), after which the robot tips forward over that foot. Only
*forward progress* counts as walking in a prediction: a touchdown counts when it puts the
stance toe more than the guard's ``min_lead`` ahead of every stance toe before it, so a
backward step, or both feet chattering in double support, is not a step towards
``touchdowns`` (it is not a fall either).

:func:`fall_reason` is the fall criterion every biped experiment uses.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ...exceptions import InvalidParameter
from . import model as biped

FALL_HIP_HEIGHT = 0.7  # [m]
FALL_TORSO_ANGLE = np.deg2rad(60.0)  # [rad]


def fall_reason(x: np.ndarray) -> str | None:
    """Why the state ``x`` (ours) is a fall, or ``None``: hip below :data:`FALL_HIP_HEIGHT` [m],
    ``|theta_t|`` above :data:`FALL_TORSO_ANGLE` [rad], or a non-finite state."""
    if not np.all(np.isfinite(x)):
        return "diverged: non-finite state"
    if x[1] < FALL_HIP_HEIGHT:
        return f"fell: hip height {x[1]:.3f} m < {FALL_HIP_HEIGHT} m"
    if abs(x[4]) > FALL_TORSO_ANGLE:
        return f"fell: |theta_t| = {np.degrees(abs(x[4])):.1f} deg > 60 deg"
    return None


@dataclass(frozen=True)
class StartupKick:
    """Constant torques over the first ``duration`` [s] of the first plan.

    Attributes:
        u_stance: ``u_s`` [N m] (stance motor; positive turns the stance leg forward, the torso back).
        u_swing: ``u_m`` [N m] (swing motor; negative swings the swing leg forward).
        duration: [s]; ``0`` is no kick.
    """

    u_stance: float = 0.0
    u_swing: float = 0.0
    duration: float = 0.0

    def __post_init__(self) -> None:
        for name in ("u_stance", "u_swing", "duration"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise InvalidParameter(name, value, "a finite number")
        if self.duration < 0:
            raise InvalidParameter("duration", self.duration, "a duration >= 0 [s]")

    def apply(self, plan: np.ndarray, ts: float, u_max: float) -> np.ndarray:
        """``plan`` (N, 2) with its first ``round(duration / ts)`` rows set to the kick, clipped to ``u_max``."""
        out = plan.copy()
        k = min(len(out), int(round(self.duration / ts)))
        out[:k] = np.clip([self.u_stance, self.u_swing], -u_max, u_max)
        return out


#: no kick first (the paper's loop); then swing-leg kicks (the swing leg forward, 10-30 N m, with
#: and without a 10 N m stance-motor torque either way, 0.15 s and 0.3 s), for starts that fall
#: forward; then stance-motor pushes (15 and 30 N m turning the stance leg forward against the
#: torso, the swing leg idle or forward, 0.1-0.4 s), for starts that fall backward
DEFAULT_KICKS: tuple[StartupKick, ...] = (
    (StartupKick(),)
    + tuple(StartupKick(us, um, d) for d in (0.15, 0.3) for um in (-10.0, -20.0, -30.0) for us in (0.0, 10.0, -10.0))
    + tuple(StartupKick(us, um, d) for d in (0.1, 0.25, 0.4) for us in (15.0, 30.0) for um in (0.0, -15.0, -30.0))
)


#: backward-step kicks (tried after :data:`DEFAULT_KICKS` when the guard counts backward steps):
#: the swing leg swung back (5-15 N m, 0.1-0.3 s), the stance motor idle or +-10 N m, for starts
#: that fall backward
BACKWARD_KICKS: tuple[StartupKick, ...] = tuple(
    StartupKick(us, um, d) for d in (0.1, 0.15, 0.3) for um in (5.0, 10.0, 15.0) for us in (0.0, -10.0, 10.0)
)


@dataclass
class StartupChoice:
    """The kick chosen for a start and what the predictions said.

    Attributes:
        kick: the chosen kick.
        predictions: per kick tried, in order: ``{"kick", "walked", "touchdowns", "time_s"}``
            (``time_s``: when the prediction stopped, a fall or the last touchdown counted).
        seconds: wall time of all predictions [s].
    """

    kick: StartupKick
    predictions: list = field(default_factory=list)
    seconds: float = 0.0

    def record(self) -> dict:
        """JSON-ready: the kick, the number of predictions and their wall time."""
        return {"kick": asdict(self.kick), "candidates_tried": len(self.predictions), "seconds": self.seconds,
                "predicted_walk": bool(self.predictions and self.predictions[-1]["walked"])}


class _ForwardSteps:
    """The stop predicate of a prediction: counts the touchdowns of ``plant`` and those that step
    forward (the new stance toe more than ``guard.min_lead`` ahead of every stance toe before)."""

    def __init__(self, plant, guard, x0: np.ndarray, touchdowns: int, ts: float):
        self.plant, self.guard, self.wanted, self.ts = plant, guard, touchdowns, ts
        self.toe_max = guard.feet(x0[: guard.model.nq])[1][0]
        self.n = self.n_all = self.steps = 0

    def __call__(self, t: float, x: np.ndarray) -> str | None:
        self.steps += 1
        events = self.plant.touchdowns()
        if events:
            self.n_all += len(events)
            toe = self.guard.feet(x[: self.guard.model.nq])[1][0]
            if toe > self.toe_max + self.guard.min_lead:
                self.n += 1
            self.toe_max = max(self.toe_max, toe)
        why = fall_reason(x)
        if why is not None:
            return why
        return "walked" if self.n >= self.wanted else None


def predict(make_controller: Callable, model, x0: np.ndarray, kick: StartupKick, ts: float, u_max: float,
            seconds: float = 4.0, touchdowns: int = 3) -> dict:
    """Closed loop of a fresh controller (``make_controller()``, its first plan kicked) on the hybrid
    step ``model`` (a discretization not shared with the controller) from ``x0``: whether it makes
    ``touchdowns`` forward steps within ``seconds`` [s] without a fall. A touchdown counts when the
    new stance toe is more than ``min_lead`` ahead of every stance toe before it (see the module
    notes); ``"all_touchdowns"`` counts every touchdown."""
    from ...sim.closed_loop import simulate
    from ...sim.plants.hybrid import HybridPlant

    ctl = make_controller()
    ctl.plan = kick.apply(ctl.plan, ts, u_max)
    x = np.asarray(x0, float).copy()
    plant = HybridPlant(model)
    count = _ForwardSteps(plant, model.system.guard, x, touchdowns, ts)
    res = simulate(ctl, x, seconds, plant=plant, stop=count)
    walked = res.reason.startswith("walked")
    time_s = count.steps * ts if res.diverged else seconds
    return {"kick": asdict(kick), "walked": walked, "touchdowns": count.n, "all_touchdowns": count.n_all,
            "time_s": time_s}


def with_stance_rate(x: np.ndarray, delta: float) -> np.ndarray:
    """``x`` (ours) with the stance leg's rate changed by ``delta`` [rad/s] and the hip's velocity
    with it (the stance toe stays still)."""
    y = np.asarray(x, float).copy()
    y[7] += delta
    y[5] += np.cos(y[2]) * delta
    y[6] -= np.sin(y[2]) * delta
    return y


def choose_kick(make_controller: Callable, robot, x0: np.ndarray, ts: float, u_max: float,
                kicks: Sequence[StartupKick] = DEFAULT_KICKS, seconds: float = 4.0, touchdowns: int = 3,
                margin: float = 0.03, backend: str = "auto", scheme: str = "euler", substeps: int = 1,
                backward: bool = False, stance: str = "contact") -> StartupChoice:
    """The first kick of ``kicks`` whose :func:`predict` walks, else the one that stayed up longest.

    A kick walks when its prediction from ``x0`` walks and so do its predictions from ``x0`` with
    the stance leg's rate ``+-margin`` [rad/s] (:func:`with_stance_rate`): the closed loop is
    sensitive to its start (the plant is not the model), and a kick that walks only from the
    exact ``x0`` often falls on the plant.

    Args:
        make_controller: builds a fresh controller of the closed loop (same settings).
        robot: the biped (its hybrid Euler model at ``ts`` is the prediction's plant).
        x0: the start (ours).
        ts: control period [s]; u_max: motor limit [N m].
        kicks: candidates, tried in order.
        seconds: prediction length [s]; touchdowns: steps that count as walking.
        margin: the stance-rate offsets of the robustness check [rad/s]; ``0`` checks ``x0`` only.
        backend: the prediction's plant on the compiled hybrid loops (``"auto"``: where they built;
            ``"python"``: the Python path; ``"compiled"``: they, or
            :class:`~nvc_pin.exceptions.NativeUnavailable`; see
            :class:`~nvc_pin.dynamics.hybrid.discretization.HybridDiscretization`).
        scheme, substeps: how the prediction integrates the hybrid model (``"euler"``, 1: the
            controller's own step; ``"rk4"``, 2: the model integrated as the hybrid plant is).
        backward: the prediction's guard counts backward steps (as the controller's model does).
        stance: how the prediction's model computes the stance (:func:`~nvc_pin.systems.biped.model.make_system`).
    """
    if not kicks:
        raise InvalidParameter("kicks", kicks, "at least one StartupKick")
    t0 = time.perf_counter()
    model = biped.make_hybrid_discretization(robot, ts, scheme=scheme, substeps=substeps, backend=backend,
                                             backward=backward, stance=stance)
    out = StartupChoice(kick=kicks[0])
    best = None
    for kick in kicks:
        pred = predict(make_controller, model, x0, kick, ts, u_max, seconds, touchdowns)
        out.predictions.append(pred)
        if pred["walked"] and margin > 0:
            for delta in (margin, -margin):
                side = predict(make_controller, model, with_stance_rate(x0, delta), kick, ts, u_max, seconds,
                               touchdowns)
                if not side["walked"]:
                    pred["walked"] = False
                    pred["robust"] = f"falls with the stance rate {delta:+g} rad/s"
                    break
        if pred["walked"]:
            out.kick = kick
            break
        score = (pred["touchdowns"], pred["time_s"])
        if best is None or score > best[0]:
            best = (score, kick)
    else:
        out.kick = best[1]
    out.seconds = time.perf_counter() - t0
    return out
