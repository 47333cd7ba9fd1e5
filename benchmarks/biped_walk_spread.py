"""How much one biped walk says: the same walk from rest, started ``--walks`` times with the torso's
rate offset by ``i * --offset`` [rad/s] (``i = 0, 1, ...``; 1e-7 by default, far below anything a
sensor resolves), on a plant that is not the controller's model.

A closed loop of NVC amplifies rounding: a walk that falls or not at one start can go the other way
at a start that differs in the seventh decimal. Where the gait is robust every walk stays up; where
it is marginal, a single walk is a coin toss, and this prints the count.

Run: ``python benchmarks/biped_walk_spread.py [--plant mujoco] [--torso-mass 1.1] [--horizon 1.0]
[--iterations 3] [--stance auto|pinned|contact] [--walks 8] [--duration 60] [--jobs 2] [--json F]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from functools import partial

from nvc_pin.control import NVCSettings
from nvc_pin.experiments.biped.walk import BipedLoop, BipedParams, summarize
from nvc_pin.experiments.parallel import parallel_map
from nvc_pin.systems.biped import model as biped


def walk(i: int, args) -> dict:
    """Walk ``i``: the torso's rate offset by ``i * args.offset``; its status, touchdowns and real-time factor."""
    loop = BipedLoop(BipedParams(plant=args.plant, torso_mass_scale=args.torso_mass, horizon=args.horizon,
                                 stance=args.stance, nvc=NVCSettings.biped(iterations=args.iterations)))
    x0 = biped.standing_state()
    x0[9] += i * args.offset
    run = loop.run(x0, args.duration)
    run.plant = loop.plant_record()
    s = summarize(run, loop)
    return {"walk": i, "offset": i * args.offset, "fell": bool(s["fell"]), "status": s["status"],
            "steps": int(s["steps"]), "rtf": float(s["realtime_factor_with_plant"])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", choices=("hybrid", "mujoco"), default="mujoco")
    ap.add_argument("--torso-mass", type=float, default=1.0, help="the plant's torso mass and inertia x F")
    ap.add_argument("--horizon", type=float, default=BipedParams().horizon, help="NVC horizon T [s]")
    ap.add_argument("--iterations", type=int, default=NVCSettings.biped().iterations)
    ap.add_argument("--stance", choices=("auto", "pinned", "contact"), default="auto",
                    help="the controller's stance (BipedParams.stance)")
    ap.add_argument("--walks", type=int, default=8)
    ap.add_argument("--offset", type=float, default=1e-7, help="torso rate offset per walk [rad/s]")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time per walk [s]")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    if args.walks < 1 or args.duration <= 0 or args.iterations < 1:
        print("--walks and --iterations must be >= 1 and --duration > 0", file=sys.stderr)
        return 2
    rows = parallel_map(partial(walk, args=args), list(range(args.walks)), jobs=args.jobs, progress=False)
    print(f"{datetime.datetime.now().isoformat(timespec='seconds')}, {platform.machine()}, {os.cpu_count()} cores; "
          f"plant {args.plant}, torso x{args.torso_mass:g}, T = {args.horizon:g} s, {args.iterations} iterations, "
          f"stance {args.stance}, "
          f"{args.duration:g} s per walk")
    print("| walk | torso rate offset [rad/s] | outcome | touchdowns | real-time factor |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['walk']} | {r['offset']:.1e} | {r['status']} | {r['steps']} | {r['rtf']:.2f} |")
    stayed = sum(not r["fell"] for r in rows)
    print(f"{stayed} of {len(rows)} walks stay up for {args.duration:g} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"args": vars(args), "rows": rows, "stayed": stayed}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
