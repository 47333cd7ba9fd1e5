"""The options every closed-loop command shares: the plant, its sensing, and the paper's setting.

``--plant model|rk4|mujoco`` (default ``rk4``: not the controller's own model),
``--plant-substeps N``, ``--plant-mass-scale LINK=F`` and ``--plant-damping JOINT=D``
(repeatable), ``--noise SIGMAS`` (tangent-space standard deviations; the cart-pole's order is
``x_c, theta, xdot_c, thetadot``), ``--noise-seed N``, ``--delay STEPS``, ``--torque-rate HZ``
(the controller's law between updates at that rate; default: zero-order hold over each period;
without ``--plant-substeps`` the rk4 plant then takes the smallest multiple of ``ts * HZ`` steps
that is at least 5, :class:`~nvc_pin.sim.plants.PlantSpec`); and, for the cart-pole, ``--paper``
(:meth:`~nvc_pin.systems.cartpole.CartPoleParams.paper`).
"""

from __future__ import annotations

import argparse
import math

from ..sim.plants import PLANT_KINDS, PlantSpec, parse_damping, parse_mass_scale
from .arguments import count, positive_float


def _noise(text: str) -> tuple[float, ...]:
    """``"0.001,0.002,0.01,0.02"`` -> standard deviations (finite, ``>= 0``)."""
    try:
        values = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not comma-separated numbers") from None
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: standard deviations must be finite and >= 0")
    return values


def add_plant_options(parser: argparse.ArgumentParser) -> None:
    """Add the plant, noise and delay options (one argument group) to ``parser``."""
    g = parser.add_argument_group("plant", "the simulated robot and what the controller sees of it")
    g.add_argument("--plant", choices=PLANT_KINDS, default="rk4",
                   help="model: the controller's own discretization; rk4: RK4 on Pinocchio's model with "
                        "--plant-substeps steps per period; mujoco: MuJoCo on the robot's URDF (default rk4)")
    g.add_argument("--plant-substeps", type=count(1), default=None, metavar="N",
                   help="rk4: integration steps per control period (default 5; with --torque-rate the smallest "
                        "multiple of ts * HZ that is at least 5)")
    g.add_argument("--plant-mass-scale", action="append", metavar="LINK=F",
                   help="multiply a link's mass and rotational inertia by F > 0 (repeatable), e.g. pole=1.2")
    g.add_argument("--plant-damping", action="append", metavar="JOINT=D",
                   help="a viscous force -D v on a joint [N s/m or N m s/rad] (repeatable), e.g. hinge=0.05")
    g.add_argument("--noise", type=_noise, default=None, metavar="SIGMAS",
                   help="measurement noise: comma-separated standard deviations on the tangent space, one for "
                        "all or 2 nv values (cart-pole: x_c, theta, xdot_c, thetadot, e.g. 0.001,0.002,0.01,0.02)")
    g.add_argument("--noise-seed", type=count(0), default=0, metavar="N", help="seed of the noise (default 0)")
    g.add_argument("--delay", type=count(0), default=0, metavar="STEPS",
                   help="actuation delay in control periods (default 0)")
    g.add_argument("--torque-rate", type=positive_float, default=None, metavar="HZ",
                   help="apply the controller's law between updates (NVC: its feedback rollout's gains around "
                        "the nominal) HZ times per second, e.g. 1000; the plant's steps must give it (default: "
                        "zero-order hold of each control over its period)")


def add_paper_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--paper``: the cart-pole's Table II setting instead of the default parameters."""
    parser.add_argument("--paper", action="store_true",
                        help="the paper's Table II setting (CartPoleParams.paper(): T = 2.2 s, Q only, "
                             "NVCSettings.paper() on the open rollout) instead of the robust defaults; the NVC "
                             "options given change it")


def plant_spec(args: argparse.Namespace) -> PlantSpec:
    """The :class:`~nvc_pin.sim.plants.PlantSpec` of the options of :func:`add_plant_options`.

    Raises:
        InvalidParameter: a malformed ``LINK=F`` / ``JOINT=D``, or parameter changes with ``--plant model``.
    """
    scale, damping = parse_mass_scale(args.plant_mass_scale), parse_damping(args.plant_damping)
    noise = args.noise[0] if args.noise is not None and len(args.noise) == 1 else args.noise
    rate = getattr(args, "torque_rate", None)
    substeps = args.plant_substeps if args.plant_substeps is not None or rate is not None else 5
    return PlantSpec(kind=args.plant, substeps=substeps, scale_mass=scale, damping=damping,
                     noise=noise, noise_seed=args.noise_seed, delay=args.delay, torque_rate=rate)


def plant_from_args(args: argparse.Namespace, robot, ts: float):
    """The plant the options ask for (``None`` for ``--plant model``; :meth:`PlantSpec.build`)."""
    return plant_spec(args).build(robot, ts)


def cartpole_params(args: argparse.Namespace, **changes):
    """``CartPoleParams.paper(**changes)`` with ``--paper``, else ``CartPoleParams(**changes)``."""
    from ..systems.cartpole import CartPoleParams

    return CartPoleParams.paper(**changes) if getattr(args, "paper", False) else CartPoleParams(**changes)
