"""`quadgen plot`: pitch/roll vs setpoints, U2/U3 below, step metrics annotated, runs overlaid."""
from __future__ import annotations

import sys

from quadgen.commands._numbers import WAIT_SECONDS, number


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="plot pitch/roll step responses of run CSVs (sim/sil/pil/telemetry), overlaid",
        description="Pitch and roll against their setpoints (figures 8-9), U2/U3 below, with overshoot, "
                    "rise time (10-90%%) and steady-state error of the largest setpoint step annotated.")
    p.add_argument("runs", nargs="+", metavar="RUN.csv")
    p.add_argument("--out", default=None, help="PNG to write (default: first run's name with .png)")
    p.add_argument("--label", action="append", default=None, help="legend label per run (repeat)")
    p.add_argument("--title", default=None)
    p.add_argument("--live", action="store_true",
                   help="re-render every second while `quadgen telemetry` records (reads RUN.csv.part)")
    p.add_argument("--every", type=number(0, 3600, what="an interval in seconds"), default=1.0, help=argparse_help_every())
    p.add_argument("--timeout", type=WAIT_SECONDS, default=None, help="--live: stop after this many seconds")
    p.set_defaults(func=run)


def argparse_help_every() -> str:
    return "--live: seconds between renders"


def run(args) -> int:
    from pathlib import Path

    from quadgen.host.plot import PlotError, live, plot_runs

    if args.label and len(args.label) != len(args.runs):
        raise PlotError(f"{len(args.label)} --label for {len(args.runs)} runs: give one per run or none")
    out = Path(args.out) if args.out else Path(args.runs[0]).with_suffix(".png")
    if args.live:
        n = live(args.runs, out, every_s=args.every, timeout_s=args.timeout,
                 log=lambda s: print(s, file=sys.stderr) if sys.stderr.isatty() else None)
        print(f"{out} ({n} renders)")
        return 0
    res = plot_runs(args.runs, out, labels=args.label, title=args.title)
    print(str(out))
    from quadgen.host.plot import _fmt_metrics
    for label, axes in res.items():
        print(f"  {label}: pitch {_fmt_metrics(axes.get('theta'))} | roll {_fmt_metrics(axes.get('phi'))}")
    return 0
