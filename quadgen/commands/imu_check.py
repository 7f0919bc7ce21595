"""`quadgen imu-check`: the board's attitude live, and a pose judged PASS/FAIL (props off)."""
from __future__ import annotations

from quadgen.commands._common import add_link_arguments
from quadgen.commands._numbers import number


def register(sub) -> None:
    from quadgen.host.imucheck import EXPECT, POSES
    p = sub.add_parser("imu-check", help="live roll, pitch, yaw and rates; PASS/FAIL for a pose",
                       description="Reads the board's ATTITUDE (MAVLink's convention, FRD body axes) and shows "
                                   f"roll, pitch, yaw and the body rates with what each should read ({EXPECT}). "
                                   "With --pose it asks for that pose and says PASS or FAIL (exit 1), bounded by "
                                   "--seconds. Hold the board still for its first seconds (gyro calibration).")
    p.add_argument("--pose", choices=sorted(POSES), help="judge one pose: " +
                   "; ".join(f"{k}: {v.words}" for k, v in POSES.items()))
    p.add_argument("--seconds", type=number(0, 600, what="a time in seconds"), default=20.0, metavar="S",
                   help="how long to watch, or to wait for the pose (default: 20, at most 600)")
    add_link_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.errors import QuadgenError
    from quadgen.host.imucheck import EXPECT, POSES, watch
    from quadgen.host.ports import resolve_port
    from quadgen.host.runlog import Link

    pose = POSES.get(args.pose)
    port = resolve_port(args.port)
    link = Link(port, args.baud, reset=not args.no_reset)
    try:
        link.wait_heartbeat(args.wait)
        print(f"expected: {EXPECT}", flush=True)
        if pose is not None:
            print(f"now {pose.words} (within {args.seconds:g} s)", flush=True)
        verdict = watch(link, args.seconds, pose, say=lambda s: print(s, flush=True))
    finally:
        link.close()
    if verdict is None:
        raise QuadgenError(f"no ATTITUDE from the board on {port} in {args.seconds:g} s: is this quadgen firmware?")
    if pose is None:
        return 0
    print(f"{pose.name}: {'PASS' if verdict == 'PASS' else 'FAIL: ' + verdict}")
    return 0 if verdict == "PASS" else 1
