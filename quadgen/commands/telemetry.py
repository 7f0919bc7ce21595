"""`quadgen telemetry`: record the board's MAVLink telemetry to CSV + .tlog (or replay a capture)."""
from __future__ import annotations

import signal
import sys
from pathlib import Path

from quadgen.commands._common import add_link_arguments
from quadgen.commands._numbers import FLIGHT_SECONDS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "telemetry", help="record board/PIL telemetry to CSV + .tlog, or --replay a capture",
        description="Record MAVLink telemetry from the board (or the PIL pty): one CSV row per ATTITUDE "
                    "frame and the raw frames as a .tlog. --replay decodes a .tlog or a raw byte capture.")
    add_link_arguments(p)
    p.add_argument("--duration", type=FLIGHT_SECONDS, default=None, help="seconds to record after the first HEARTBEAT "
                   "(default: until Ctrl-C)")
    p.add_argument("--out", default="run.csv", help="CSV output (the .tlog goes next to it)")
    p.add_argument("--tlog", default=None, help="the .tlog output (default: OUT with .tlog)")
    p.add_argument("--replay", metavar="FILE", default=None,
                   help="decode a recorded .tlog or raw byte capture instead of a port")
    p.set_defaults(func=run)


def _sigterm_as_interrupt() -> None:
    def handler(signum, frame):
        raise KeyboardInterrupt
    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (tests calling main() from a thread)
        pass


def run(args) -> int:
    from quadgen.host import runlog
    from quadgen.host.ports import resolve_port

    out = Path(args.out)
    tlog = Path(args.tlog) if args.tlog else out.with_suffix(".tlog")
    if args.replay:
        res = runlog.replay(args.replay, out, tlog)
        print(runlog.summary(res))
        return 0
    _sigterm_as_interrupt()
    port = resolve_port(args.port)
    link = runlog.Link(port, args.baud, reset=not args.no_reset)
    try:
        print(f"listening on {port} at {args.baud} baud (waiting up to {args.wait:g} s for the board's HEARTBEAT; "
              f"{'opened without a DTR edge' if args.no_reset else 'the open reset the board: it boots through its bootloader, ~1 s'})",
              file=sys.stderr)
        res = runlog.record(link, out, tlog, duration=args.duration, wait_s=args.wait)
    finally:
        link.close()
    print(runlog.summary(res))
    return 0
