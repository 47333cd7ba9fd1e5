"""``nvc-pin urdf NAME`` with a tool task: the tool frame to a pose (``--target-pose``), along a path
(``--track circle|figure8|FILE``) or to random reachable poses (``--sweep-targets N``), with NVC
on the frame cost (:mod:`nvc_pin.systems.arm`) and its feedback law between updates at the torque
rate (``--torque-rate``, default 1 kHz here).

The tool is ``--target-frame`` (default: the last frame of the arm's chain, not a finger's).
``--meshcat`` with ``--target-frame`` and no pose or path is interactive: the live viewer's sliders
(x, y, z, roll, pitch, yaw), a pause button and a push button act while NVC runs for ``--duration``
(:func:`nvc_pin.systems.arm.interactive.run_interactive`). ``--html`` records the target's frame and
both paths. The path
is centred at ``--track-centre`` (default: so that it starts at the tool's start), of size
``--track-size`` [m] (a circle's radius, a figure eight's half width), period ``--track-period`` [s],
in the plane of ``--track-normal``; the orientation is the tool's at the start. A pose is reached
within ``--pose-tol`` [m] and ``--angle-tol`` [deg]; a path's RMS error is taken after its first
period. Exit status 0 when every pose is reached, or the path's RMS error is within ``--rms-tol``.
"""

from __future__ import annotations

import json

import numpy as np

#: the torque rate of a tool task when --torque-rate is not given [Hz]
DEFAULT_TORQUE_RATE = 1000.0


def wants_tool_task(args) -> bool:
    """Whether the options ask for a tool task rather than a posture."""
    return any(getattr(args, k, None) is not None for k in ("target_pose", "track", "sweep_targets", "target_frame"))


def _torque_rate(args) -> float | None:
    """``--torque-rate``, else :data:`DEFAULT_TORQUE_RATE`; ``None`` (zero-order hold) with ``--hold-torques``."""
    if args.hold_torques:
        return None
    rate = getattr(args, "torque_rate", None)
    return DEFAULT_TORQUE_RATE if rate is None else float(rate)


def _start(robot, frame: str, args):
    from ..systems.arm.kinematics import ready_posture
    from ..systems.reach import check_within_limits, configuration
    from .urdf import _parse_floats

    start = _parse_floats(args.start_q, "--start-q")
    q0 = ready_posture(robot, frame) if start is None else configuration(robot, start, "--start-q")
    check_within_limits(robot, q0, "--start-q")
    return q0


def _target(robot, frame: str, q0, args):
    """The :class:`~nvc_pin.systems.arm.Target` of the options."""
    import pinocchio as pin

    from ..ocp.frame_cost import frame_id
    from ..systems.arm import CirclePath, Figure8Path, PoseTarget, WaypointPath, parse_pose
    from .urdf import _parse_floats

    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q0)
    start = d.oMf[frame_id(robot, frame)]
    if args.track is None:
        if args.target_pose is None:  # --target-frame alone: 10 cm up from the start
            return PoseTarget(pin.SE3(start.rotation.copy(), start.translation + np.array([0.0, 0.0, 0.1])))
        return PoseTarget(parse_pose(args.target_pose, start.rotation))
    if args.track in ("circle", "figure8"):
        normal = _parse_floats(args.track_normal, "--track-normal")
        cls = CirclePath if args.track == "circle" else Figure8Path
        probe = cls(np.zeros(3), args.track_size, args.track_period, start.rotation, normal)
        centre = _parse_floats(args.track_centre, "--track-centre")
        if centre is None:  # the path starts at the tool
            centre = start.translation - probe.pose_at(0.0).translation
        return cls(centre, args.track_size, args.track_period, start.rotation, normal)
    return WaypointPath.from_csv(args.track, start.rotation)


def _header(robot, task) -> None:
    print(f"nvc-pin urdf {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu} tool task")
    print("  defaults, chosen from the model:")
    for line in task.describe().splitlines():
        print(f"    {line}")


def _sweep(args, robot, spec, frame: str, q0) -> int:
    from ..systems.arm import sweep_targets

    s = sweep_targets(robot, args.sweep_targets, args.seed, frame=frame, duration=args.duration, plant=spec,
                      start_q=q0, torque_rate=_torque_rate(args), **_reach_options(args))
    if args.json:
        from ..experiments.provenance import stamp

        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(stamp(s), fh, indent=2, default=float)
    ok = 0
    for i, r in enumerate(s["runs"]):
        reached = r["reached"] and r.get("final_position_m", 1) <= args.pose_tol and \
            r.get("final_angle_deg", 1e9) <= args.angle_tol
        ok += bool(reached)
        if args.quiet:
            continue
        if "final_position_m" not in r:
            print(f"  pose {i:3d}: NOT started: {r['reason']}")
            continue
        print(f"  pose {i:3d}: {'reached' if reached else 'NOT reached'}: final {1e3 * r['final_position_m']:.3f} mm, "
              f"{r['final_angle_deg']:.3f} deg; limit excursion {r['limit_violation']:.3g}, largest |u|/u_max "
              f"{r['torque_share']:.2f}; compute {r['compute_ms_median']:.2f} ms/update (period "
              f"{1e3 * r['dt']:g} ms) ({r['status']})")
    if not args.quiet:
        print(f"  result: reached {ok}/{s['count']} poses within {args.pose_tol * 1e3:g} mm and {args.angle_tol:g} deg; "
              f"worst final {1e3 * s['final_position_max_m']:.3f} mm, {s['final_angle_max_deg']:.3f} deg; compute "
              f"median {s['compute_ms_median']:.2f} ms/update, p90 {s['compute_ms_p90']:.2f}")
    else:
        print(json.dumps({"reached": ok, "count": s["count"]}))
    return 0 if ok == s["count"] else 1


def _reach_options(args) -> dict:
    from .urdf import _settings

    return _settings(args)


def run(args, robot, spec) -> int:
    """The tool task of the options (see the module)."""
    from ..sim.plants.record import format_plant
    from ..systems.arm import arm_task, run_arm_task, tool_frame

    frame = tool_frame(robot) if args.target_frame is None else args.target_frame
    q0 = _start(robot, frame, args)
    if args.sweep_targets:
        return _sweep(args, robot, spec, frame, q0)
    if args.meshcat and args.track is None and args.target_pose is None:
        return _interactive(args, robot, spec, frame, q0)
    target = _target(robot, frame, q0, args)
    task = arm_task(robot, target, frame, q0, **_reach_options(args))
    if not args.quiet:
        _header(robot, task)
    period = getattr(target, "period", None)
    after = period if period is not None else 0.0
    run = run_arm_task(task, args.duration, spec, torque_rate=_torque_rate(args), progress=not args.quiet)
    s = run.summary(after)
    summary = {**run.result.summary(), **s, "target": target.describe(), "frame": frame}
    from .main import write_outputs

    write_outputs(args, run.result, summary, markers=_markers(run) if (args.html or args.meshcat) else None)
    moving = target.moves
    ok = (s["rms_position_m"] <= args.rms_tol) if moving else \
        (s["reached"] and s["final_position_m"] <= args.pose_tol and s["final_angle_deg"] <= args.angle_tol)
    if not args.quiet:
        held = "" if s["torque_rate"] else "; torques held over each period"
        print(f"  plant: {format_plant(summary['plant'])}{held}")
        if moving:
            print(f"  result: RMS tool error after {after:g} s {1e3 * s['rms_position_m']:.2f} mm (largest "
                  f"{1e3 * s['max_position_m']:.2f} mm) {'within' if ok else 'ABOVE'} {1e3 * args.rms_tol:g} mm "
                  f"({s['status']})")
        else:
            print(f"  result: {'REACHED' if ok else 'NOT reached'}: final {1e3 * s['final_position_m']:.3f} mm, "
                  f"{s['final_angle_deg']:.3f} deg; limit excursion {s['limit_violation']:.3g}, largest |u|/u_max "
                  f"{s['torque_share']:.2f} ({s['status']})")
        print(f"  compute/update median {s['compute_ms_median']:.2f} ms, p90 {s['compute_ms_p90']:.2f} ms (period "
              f"{1e3 * task.problem.dt:g} ms)")
    elif args.json is None:
        print(json.dumps({k: s[k] for k in ("final_position_m", "final_angle_deg", "rms_position_m", "status")}))
    return 0 if ok else 1


def _markers(run):
    """The target's frame (animated) and the tool's and the target's paths, for the recording."""
    from ..viz.arm_view import arm_task_markers

    e = run.errors
    return arm_task_markers(e.tool, e.target, e.target_poses)


def _interactive(args, robot, spec, frame: str, q0) -> int:
    """``--meshcat`` with a pose task: the live viewer's sliders move the target while NVC runs."""
    from ..systems.arm.interactive import run_interactive
    from ..viz import MeshcatServer

    with MeshcatServer() as server:
        print(f"  Meshcat viewer: {server.url} (open it; the controls' sliders move the target, "
              f"'pause / resume' holds the run, 'push the tool' kicks it; Ctrl-C ends)", flush=True)
        try:
            run = run_interactive(robot, server, args.duration, frame=frame, start_q=q0, plant=spec,
                                  torque_rate=_torque_rate(args), **_reach_options(args))
        except KeyboardInterrupt:
            print("  interrupted")
            return 130
    s = run.summary()
    if args.html or args.json:
        from .main import write_outputs

        args.meshcat = False
        write_outputs(args, run.result, {**run.result.summary(), **s, "frame": frame}, markers=_markers(run))
    print(f"  final tool error {1e3 * s['final_position_m']:.3f} mm, {s['final_angle_deg']:.3f} deg "
          f"({s['status']}); compute/update median {s['compute_ms_median']:.2f} ms")
    return 0


def add_options(p) -> None:
    """The tool-task options of ``nvc-pin urdf``."""
    from .arguments import count, positive_float

    g = p.add_argument_group("tool task", "the tool frame to a pose or along a path instead of a posture")
    g.add_argument("--target-frame", default=None, metavar="FRAME",
                   help="the tool frame (default: the last frame of the arm's chain, not a finger's)")
    g.add_argument("--target-pose", default=None, metavar="X,Y,Z[,R,P,Y]",
                   help="the tool's target [m, rad; roll, pitch, yaw about the world's x, y, z]; without the "
                        "angles the tool keeps its start orientation")
    g.add_argument("--track", default=None, metavar="circle|figure8|FILE",
                   help="follow a path: a circle, a figure eight, or a CSV of t,x,y,z[,roll,pitch,yaw] waypoints")
    g.add_argument("--track-size", type=positive_float, default=0.05,
                   help="circle radius / figure-eight half width [m] (default 0.05: a 10 cm circle)")
    g.add_argument("--track-period", type=positive_float, default=2.0, help="the path's period [s] (default 2)")
    g.add_argument("--track-centre", default=None, metavar="X,Y,Z",
                   help="the path's centre [m] (default: so that the path starts at the tool)")
    g.add_argument("--track-normal", default="0,0,1", metavar="NX,NY,NZ",
                   help="the normal of the path's plane (default 0,0,1: horizontal)")
    g.add_argument("--sweep-targets", type=count(1), default=None, metavar="N",
                   help="reach N random reachable poses (forward kinematics of random postures in the limits)")
    g.add_argument("--hold-torques", action="store_true",
                   help="hold each update's torque over the period instead of the feedback law at --torque-rate "
                        f"(a tool task's default rate: {DEFAULT_TORQUE_RATE:g} Hz)")
    g.add_argument("--pose-tol", type=positive_float, default=2e-3, help="reached: within this [m] (default 0.002)")
    g.add_argument("--angle-tol", type=positive_float, default=2.0, help="reached: within this [deg] (default 2)")
    g.add_argument("--rms-tol", type=positive_float, default=5e-3,
                   help="a path is followed: RMS error after the first period within this [m] (default 0.005)")
