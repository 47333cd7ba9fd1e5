"""Which result of each experiment the README shows: the plainest of its group (:func:`headlines`)."""

from __future__ import annotations

from .format import params_of
from .results import SECTIONS, Result

#: plants in the order a headline row prefers them (a plant that is not the model first)
PLANT_ORDER = ("rk4", "hybrid", "mujoco", "model")


def plant_kind(d: dict) -> str:
    """The kind of plant a result ran on (``"rk4"``, ``"hybrid"``, ``"mujoco"``, ``"model"``, ...)."""
    plant = d.get("plant")
    if isinstance(plant, dict):
        return str(plant.get("kind", plant.get("plant", "-")))
    return str(plant or params_of(d).get("plant", "-"))


def paper_setting(d: dict) -> bool:
    """Whether a result is of Table II's setting (``--paper``, or the open-loop rollout)."""
    return bool(d.get("paper_setting")) or params_of(d).get("rollout") == "open"


def changes(d: dict) -> int:
    """How many ways a result departs from its experiment's plain setting (noise, a delay, changed
    masses or damping, another force limit or torso mass, controller overrides)."""
    plant = d.get("plant") if isinstance(d.get("plant"), dict) else {}
    params = params_of(d)
    n = sum(bool(plant.get(k)) for k in ("noise", "delay", "scale_mass", "damping"))
    n += params.get("u_max", 20.0) != 20.0 and d.get("robot", "cartpole") == "cartpole" and "fell" not in d
    n += params.get("torso_mass_scale", 1.0) != 1.0
    return n + bool(d.get("overrides"))


def _group(r: Result) -> tuple:
    """The rows of the README: one per kind, and per setting and plant where those change the story."""
    if r.kind == "cartpole-run":
        return (paper_setting(r.data), plant_kind(r.data) == "model")
    if r.kind == "montecarlo":
        return (paper_setting(r.data), plant_kind(r.data))
    iterations = params_of(r.data).get("iterations")  # the biped's kinds all record it
    if r.kind == "biped-run":  # Table II's T = 1.0 s, another horizon, more iterations: different stories
        return (plant_kind(r.data), params_of(r.data).get("horizon"), iterations)
    if r.kind == "biped-starts":  # off the mirror (MuJoCo, another torso mass): a story of its own
        p = params_of(r.data)
        return (r.data.get("seed"), iterations, p.get("plant", "hybrid"), p.get("torso_mass_scale", 1.0))
    if r.kind == "biped-pushes":
        return (iterations,)
    return ()


def _rank(r: Result) -> tuple:
    plant = plant_kind(r.data)
    return (changes(r.data), PLANT_ORDER.index(plant) if plant in PLANT_ORDER else len(PLANT_ORDER),
            -float(r.data.get("duration") or 0.0), r.name)


def headlines(results: list[Result]) -> list[tuple[Result, list[Result]]]:
    """One ``(headline, others)`` per kind and :func:`_group`: the plainest result (fewest
    :func:`changes`, a plant that is not the model, the longest) and the rest of its group."""
    groups: dict[tuple, list[Result]] = {}
    for r in results:
        groups.setdefault((list(SECTIONS).index(r.kind), r.kind, *_group(r)), []).append(r)
    out = []
    for key in sorted(groups, key=str):
        members = sorted(groups[key], key=_rank)
        out.append((members[0], members[1:]))
    def order(ho):
        plant = plant_kind(ho[0].data)
        return (list(SECTIONS).index(ho[0].kind), paper_setting(ho[0].data),
                PLANT_ORDER.index(plant) if plant in PLANT_ORDER else len(PLANT_ORDER), ho[0].name)

    return sorted(out, key=order)


def merged_montecarlo(head: Result, others: list[Result]) -> Result:
    """The headline Monte Carlo with the controllers of its plain companions (same trials, seed,
    duration) added, e.g. SAC's run beside NVC's."""
    d = dict(head.data, summary=dict(head.data.get("summary", {})))
    same = ("trials_per_controller", "seed", "duration")
    for o in others:
        if changes(o.data) == 0 and all(o.data.get(k) == head.data.get(k) for k in same):
            for name, s in o.data.get("summary", {}).items():
                d["summary"].setdefault(name, s)
    return Result(head.path, head.name, d, head.kind)
