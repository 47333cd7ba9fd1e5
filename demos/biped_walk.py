"""The three-link biped walks from standing at rest under NVC (paper Section V-B, Figs. 6-7).

Stance on leg 1 (a contact constraint at its toe), touchdown of the other toe as a plastic impact
followed by a swap of the legs, the plant RK4 with 2 substeps per 10 ms period against the
controller's Euler model, and NVC with Table II's weights (``T = 0.7`` s by default; Table II's
1.0 with ``--horizon 1.0``). ``--torso-kick K --every E`` jumps the torso's rate by ``K`` rad/s every
``E`` seconds (Fig. 7).

What you see (headless): a progress line per simulated second, then the summary as JSON: whether
it fell, the steps, the distance, the mean and steady speed, the step length and time, the stance
force and the compute per step. ``--out PREFIX`` also writes ``PREFIX.json`` and the phase plots
of Fig. 6b (``PREFIX_phase*.png``)::

    python demos/biped_walk.py --duration 30
    python demos/biped_walk.py --duration 30 --torso-kick -0.15 --every 8
    python demos/biped_walk.py --duration 300 --horizon 1.0   # Table II's T
"""

from __future__ import annotations

import argparse
import json

from nvc_pin.experiments.biped.walk import BipedParams, run_biped


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    ap.add_argument("--horizon", type=float, default=BipedParams.horizon, help="NVC horizon T [s] (Table II: 1.0)")
    nvc = BipedParams().nvc  # Table II's biped controller, NVCSettings.biped()
    ap.add_argument("--gamma", type=float, default=nvc.gamma, help=f"alpha_d = -gamma J (default {nvc.gamma:g})")
    ap.add_argument("--iterations", type=int, default=nvc.iterations,
                    help=f"Algorithm I iterations per control step (the paper: 1; default {nvc.iterations})")
    ap.add_argument("--step-memory", action="store_true", help="NVC line search starts near the last accepted step")
    ap.add_argument("--torso-kick", type=float, default=None, help="torso rate jump [rad/s], e.g. -0.15")
    ap.add_argument("--every", type=float, default=None, help="kick period [s], e.g. 8")
    ap.add_argument("--out", default=None, help="write PREFIX.json and PREFIX_phase*.png")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    params = BipedParams(horizon=args.horizon,
                         nvc=nvc.replace(gamma=args.gamma, iterations=args.iterations, step_memory=args.step_memory))
    _, summary = run_biped(
        args.duration,
        torso_kick=args.torso_kick,
        every=args.every,
        params=params,
        progress=not args.quiet,
        out_prefix=args.out,
    )
    print(json.dumps(summary, indent=2, default=str))
    return summary


if __name__ == "__main__":
    main()
