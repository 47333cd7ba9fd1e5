"""nvc_pin's side of the Crocoddyl peer: find its interpreter, hand it the problem, run it, check it.

The peer (``crocoddyl_cartpole.py``, beside this file) runs in another interpreter (Crocoddyl 3.2.1
beside ``pin`` 4.0.0); this module, in nvc_pin's, writes the problem of a :class:`~nvc_pin.ControlProblem`
as a ``cartpole_contract.CartPoleSpec`` file, runs one closed loop of the peer per
call, and checks what the peer reports against nvc_pin's own numbers before its time is used:
the cost ``J`` of the reference controls on the controllers' model (same dynamics, weights, ``dt``
and terminal ``P``) and the plant's state after them (same plant).

Repository tooling, not part of the installed package: ``nvc-pin bench cartpole`` imports it from a
checkout through :func:`nvc_pin.experiments.bench.peer.peer_runner`, which puts this folder on
``sys.path`` (so ``cartpole_contract`` is one module, the one the peer's script imports as well).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from cartpole_contract import CartPoleSpec, reference_controls  # benchmarks/peers/, this file's folder

from nvc_pin.exceptions import InvalidParameter, PeerError

#: the peer script, beside this file: it runs in another interpreter
CROCODDYL_CARTPOLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "crocoddyl_cartpole.py")
#: environment variable naming a Python interpreter that has Crocoddyl (optional peer)
CROCODDYL_PYTHON_ENV = "NVC_PIN_CROCODDYL_PYTHON"
#: the peer's warm start of ``nvc-pin bench``: the best off the model's plant (see the peer's notes)
WARM_START = "stdvec-rollout"
#: agreement the peer must reach: relative error of ``J``, max abs error of the plant's state
J_RTOL, PLANT_ATOL = 1e-9, 1e-8


def crocoddyl_python(explicit: str | None = None) -> str | None:
    """The interpreter that runs the Crocoddyl peer: ``explicit``, else ``$NVC_PIN_CROCODDYL_PYTHON``,
    else this one if it imports ``crocoddyl``; ``None`` when there is none.

    Raises:
        InvalidParameter: the path given is not an executable file.
    """
    path = explicit or os.environ.get(CROCODDYL_PYTHON_ENV)
    if path:
        if not (os.path.isfile(path) and os.access(path, os.X_OK)):
            raise InvalidParameter("crocoddyl-python", path, "the path of a Python interpreter that has crocoddyl")
        return path
    try:
        import crocoddyl  # noqa: F401
    except ImportError:
        return None
    return sys.executable


def peer_spec(problem, name: str = "") -> CartPoleSpec:
    """The :class:`CartPoleSpec` of a cart-pole :class:`~nvc_pin.ControlProblem` (its ``T``, ``dt``,
    ``Q``, ``R_u``, ``P`` and goal; a zero ``P`` is sent as none)."""
    c = problem.cost_model
    P = None if not np.any(c.P) else np.array(c.P)
    R_u = None if c.R_u is None else np.array(c.R_u)
    return CartPoleSpec(problem.horizon, problem.dt, np.array(c.Q), R_u, P, np.array(c.x_goal), name)


def peer_plant(spec) -> tuple[str, int]:
    """``(scheme, substeps)`` of the peer's plant for a :class:`~nvc_pin.sim.plants.PlantSpec`.

    Raises:
        InvalidParameter: a plant the peer does not have: MuJoCo, a changed mass or damping,
            measurement noise, an actuation delay or a torque rate.
    """
    changed = spec.scale_mass or spec.damping or spec.noise is not None or spec.delay or spec.torque_rate is not None
    if spec.kind == "mujoco" or changed:
        raise InvalidParameter("plant", f"{spec.kind} (mass {dict(spec.scale_mass)}, damping {dict(spec.damping)}, "
                               f"noise {spec.noise}, delay {spec.delay}, torque rate {spec.torque_rate})",
                               "rk4 or model without mass scaling, damping, noise, delay or torque rate for the "
                               "Crocoddyl peer (or --no-crocoddyl)")
    return ("euler", 1) if spec.kind == "model" else ("rk4", spec.substeps)


def peer_command(python: str, urdf: str, problem_file: str, plant: tuple[str, int], duration: float,
                 u_max: float, out: str, warm_start: str = WARM_START) -> list[str]:
    """The peer's command line: one closed loop of BoxFDDP with 1 iteration per control step,
    the warm start ``warm_start``, one thread, the problem of ``problem_file``, the plant
    ``(scheme, substeps)``, ``duration`` [s], ``|u| <= u_max`` [N], its JSON written to ``out``."""
    return [python, CROCODDYL_CARTPOLE, urdf, "--problem", problem_file, "--plant", plant[0],
            "--plant-substeps", str(plant[1]), "--nthreads", "1", "--umax", repr(float(u_max)),
            "--warm-starts", warm_start, "--repeats", "1", "--no-unlimited", "--duration", repr(float(duration)),
            "--json", out]


def crocoddyl_round(python: str, duration: float, problem_file: str, plant: tuple[str, int] = ("rk4", 5),
                    u_max: float = 20.0, warm_start: str = WARM_START, timeout: float = 3600.0) -> dict:
    """One closed loop of the peer in a subprocess (``OMP_NUM_THREADS=1``): its per-step median
    and p90 [ms], inversion, floor and what :func:`check_agreement` needs.

    Raises:
        PeerError: the peer exited non-zero (its last line of stderr is in the message) or wrote
            no result.
    """
    from nvc_pin.model.catalogue import project_urdf

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "croc.json")
        cmd = peer_command(python, str(project_urdf("cartpole")), problem_file, plant, duration, u_max, out,
                           warm_start)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or ["no output"])[-1]
            raise PeerError(f"the Crocoddyl peer failed ({python}, exit {proc.returncode}): {tail}")
        try:
            with open(out, encoding="utf-8") as fh:
                info = json.load(fh)
            case = info["cases"][0]
            fl = info["floor"][str(float(u_max))]
            agreement = info["agreement"][str(float(u_max))]
        except (OSError, ValueError, KeyError, IndexError) as exc:
            raise PeerError(f"the Crocoddyl peer ({python}) wrote no usable result: {exc!r}") from None
    return {"median_ms": case["total"]["median_ms"], "p90_ms": case["total"]["p90_ms"],
            "solve_median_ms": case["solve"]["median_ms"], "inverted": case["inverted"],
            "converged_at": case["t_inverted_s"], "steps": case["steps"],
            "floor_calc_calcDiff_ms": fl["calc_calcDiff_median_ms"],
            "terminal_calc_calcDiff_us": fl.get("terminal_calc_calcDiff_median_us"),
            "max_warmstart_gap": case.get("max_warmstart_gap"), "agreement": agreement,
            "check_model": info.get("check_model"), "problem": info.get("problem"), "plant": info.get("plant"),
            "warm_start": case.get("warm_start"), "line_search_trials": case.get("mean_line_search_trials"),
            "frac_full_step": case.get("frac_full_step"), "versions": info["versions"]}


def check_agreement(problem, plant, peer: dict, u_max: float) -> dict:
    """Compare the peer's ``agreement`` record with nvc_pin's numbers on ``problem``.

    Args:
        problem: the :class:`~nvc_pin.ControlProblem` whose spec the peer solved.
        plant: the :class:`~nvc_pin.sim.plants.Plant` (``None``: ``problem.discretization``).
        peer: ``{"J_reference", "plant_reference_state", "steps"}`` from the peer.
        u_max: the force limit [N] of the reference controls.

    Returns:
        ``{"J_ours", "J_crocoddyl", "J_rel_err", "plant_max_abs_err"}``.

    Raises:
        PeerError: ``J`` differs by more than :data:`J_RTOL` (relative) or the plant's state by
            more than :data:`PLANT_ATOL`: the peer does not solve the same problem.
    """
    from nvc_pin.systems.cartpole import initial_state

    x0 = initial_state(problem.robot, np.pi)
    U = reference_controls(problem.N, u_max)[:, None]
    J = float(problem.cost(x0, U))
    step = problem.discretization.step if plant is None else plant.step
    x = x0.copy()
    for u in reference_controls(int(peer["steps"]), u_max)[:, None]:
        x = step(x, u)
    J_c = float(peer["J_reference"])
    out = {"J_ours": J, "J_crocoddyl": J_c, "J_rel_err": abs(J - J_c) / max(1.0, abs(J)),
           "plant_max_abs_err": float(np.abs(x - np.asarray(peer["plant_reference_state"])).max())}
    if not (out["J_rel_err"] <= J_RTOL and out["plant_max_abs_err"] <= PLANT_ATOL):
        raise PeerError(f"the Crocoddyl peer does not solve our problem: {out} (tolerances: J {J_RTOL} relative, "
                        f"plant state {PLANT_ATOL})")
    return out
