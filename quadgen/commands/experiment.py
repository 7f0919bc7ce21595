"""`quadgen experiment`: the chapter's bench experiment (arm, step, record, disarm, plot) in one command."""
from __future__ import annotations

import signal
import sys

from quadgen.commands._common import add_link_arguments
from quadgen.commands._numbers import PHASE_SECONDS, PHASE_SECONDS_OR_0, STEP_DEGREES, WAIT_SECONDS, \
    count, number
from quadgen.codegen.build.platform import BENCH_TRAVEL_DEG


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "experiment", help="bench pitch/roll step: arm, send setpoint steps, record, disarm, plot",
        description="Arms the bench (COMMAND_LONG ARM_DISARM), sends SET_ATTITUDE_TARGET steps: SETTLE s at 0, "
                    "AMPLITUDE for HOLD s, back to 0 for HOLD s; records telemetry (CSV + .tlog); disarms at the "
                    "end, on Ctrl-C or on error; plots the response.")
    p.add_argument("kind", choices=("pitch-step", "roll-step"))
    p.add_argument("--amplitude", type=STEP_DEGREES, required=True, metavar="DEG", help="step size in degrees")
    p.add_argument("--hold", type=PHASE_SECONDS, required=True, metavar="S", help="seconds at the step (and back at 0)")
    p.add_argument("--settle", type=PHASE_SECONDS_OR_0, default=1.0, metavar="S", help="seconds at 0 before the step")
    p.add_argument("--repeat", type=count(1000, "a number of cycles"), default=1, help="number of step/return cycles")
    add_link_arguments(p)
    p.add_argument("--rate", type=number(0, 200, what="a message rate in Hz"), default=25.0,
                   help="setpoint message rate (Hz)")
    p.add_argument("--thrust", type=number(0, 1, low_open=False, what="a thrust fraction"), default=0.0,
                   help="thrust field of SET_ATTITUDE_TARGET (0..1; below the board's [firmware] takeoff_thrust, "
                        "0.05 by default, its motors stay at ground idle and the law does not act)")
    p.add_argument("--arm-timeout", type=WAIT_SECONDS, default=5.0, help="seconds to wait for the board to arm")
    p.add_argument("--out", default=None, help="CSV (default: KIND.csv; .tlog and .png next to it)")
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    import math
    from pathlib import Path

    from quadgen.host.experiment import ExperimentError, Profile, run_experiment
    from quadgen.host.ports import resolve_port

    if args.amplitude == 0:                       # the parser holds it to the rig's travel
        raise ExperimentError(f"--amplitude 0 is no step: give a non-zero amplitude, at most "
                              f"{BENCH_TRAVEL_DEG:g} degrees")

    def handler(signum, frame):
        raise KeyboardInterrupt
    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:
        pass
    out = Path(args.out) if args.out else Path(f"{args.kind}.csv")
    prof = Profile(args.kind, math.radians(args.amplitude), args.hold, args.settle, args.repeat)
    port = resolve_port(args.port)
    print(f"{args.kind} {args.amplitude:g} deg, hold {args.hold:g} s on {port}: {prof.duration:g} s armed",
          file=sys.stderr)
    res, metrics = run_experiment(port, prof, out, None if args.no_plot else out.with_suffix(".png"),
                                  baud=args.baud, wait_s=args.wait, rate_hz=args.rate, thrust=args.thrust,
                                  arm_timeout=args.arm_timeout, reset=not args.no_reset)
    if metrics:
        from quadgen.host.plot import _fmt_metrics
        axis = "theta" if args.kind == "pitch-step" else "phi"
        for label, m in metrics.items():
            print(f"{label}: {_fmt_metrics(m.get(axis))}")
    return 130 if res.reason == "Ctrl-C" else 0
