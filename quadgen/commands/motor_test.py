"""`quadgen motor-test`: spin one motor, props off, the board disarmed, bounded in throttle and time."""
from __future__ import annotations

from quadgen.commands._common import add_link_arguments
from quadgen.commands._numbers import count, number


def register(sub) -> None:
    from quadgen.host.motortest import MAX_PERCENT, MAX_SECONDS
    p = sub.add_parser("motor-test", help="spin one motor (props off, disarmed): check its place and direction",
                       description="MAV_CMD_DO_MOTOR_TEST: the board, disarmed, drives one motor's ESC at a "
                                   "throttle percentage for a few seconds, every other output at its lowest "
                                   "pulse. Check the motor that turns is the one `quadgen frame` shows, and its "
                                   "direction. Props off.")
    p.add_argument("--motor", type=count(4, what="a motor number"), required=True, metavar="N",
                   help="motor 1..4 (the frame's numbering, `quadgen frame`)")
    p.add_argument("--throttle", type=number(0, MAX_PERCENT, low_open=False, what="a throttle in percent"),
                   required=True, metavar="PCT", help=f"percent of the ESC range, at most {MAX_PERCENT:g}")
    p.add_argument("--seconds", type=number(0, MAX_SECONDS, what="a time in seconds"), default=2.0, metavar="S",
                   help=f"how long (default: 2, at most {MAX_SECONDS:g})")
    p.add_argument("--props-off", action="store_true", help="required: you have taken the propellers off")
    add_link_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.host.motortest import MotorTestError, run_motor_test
    from quadgen.host.ports import resolve_port
    from quadgen.host.runlog import Link

    if not args.props_off:
        raise MotorTestError("a motor test spins a motor: take the propellers off and say so with --props-off")
    port = resolve_port(args.port)
    link = Link(port, args.baud, reset=not args.no_reset)
    try:
        first = link.wait_heartbeat(args.wait)
        run_motor_test(link, args.motor, args.throttle, args.seconds, first, timeout_s=args.wait)
    finally:
        link.close()
    print(f"motor {args.motor}: {args.throttle:g} % for {args.seconds:g} s on {port}, done")
    return 0
