"""`quadgen bench`: the project's measured figures, run on demand (never in the tests).

Default: cycles per law step on the ATmega2560 (simavr), generated C vs CasADi's own C.
--loop: the firmware's loop budget and the highest rate held (PIL). --sim: the simulator's speed
against a Python RK4 loop and RotorPy. --robust: runs held, faults survived, bad inputs tried."""
from __future__ import annotations

from quadgen.commands._common import (add_json_argument, add_law_argument, add_mode_argument, add_numeric_argument,
                                      add_out_argument, add_params_argument, add_templates_argument, selected_laws)
from quadgen.commands._numbers import count, number


def register(sub) -> None:
    p = sub.add_parser("bench", help="cycles per law step on the ATmega2560 in simavr, vs CasADi's generated C",
                       description="Compile each law's generated C (float, fixed) and CasADi's own "
                                   "Function.generate C with avr-gcc -Os, run them in simavr and count cycles.")
    add_law_argument(p, default="all")
    add_numeric_argument(p, allow_all=True)
    add_params_argument(p)
    add_out_argument(p, "runs/bench", what="work folder")
    add_json_argument(p, "the rows")
    p.add_argument("--attitude", action="store_true",
                   help="the attitude step (qg_attitude_step, what bench mode flies) instead of the full cascade")
    p.add_argument("--profile", action="store_true",
                   help="also where quadgen's cycles go: simavr's cycles per instruction by class (multiply, "
                        "add/shift, moves, stack-frame spills, vector loads/stores, ...)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--loop", action="store_true", help="firmware loop budget per part, highest rate held (PIL)")
    what.add_argument("--sim", action="store_true", help="simulator speed: 60 s seed flight vs Python RK4, RotorPy")
    what.add_argument("--robust", action="store_true",
                      help="robustness report: Monte Carlo runs held, firmware faults survived, bad inputs tried")
    p.add_argument("--runs", type=count(100000, "a number of runs"), default=20, metavar="N",
                   help="with --robust: Monte Carlo runs per law (default 20)")
    p.add_argument("--seconds", type=number(0, 600, what="a length in seconds"), default=10.0, metavar="S",
                   help="with --loop: armed seconds per rate (default 10)")
    add_mode_argument(p, "with --loop: the firmware mode (flight: the full cascade on host position, the seed spiral)",
                      default="bench")
    p.add_argument("--repeats", type=count(1000, "a number of repeats"), default=5, metavar="K",
                   help="with --sim: timing repeats, median (default 5)")
    add_templates_argument(p)
    p.set_defaults(func=run)


def format_rows(rows) -> str:
    head = f"{'law':<14}{'numeric':<9}{'cycles':>9}{'us':>9}{'flash B':>9}{'RAM B':>7}{'CasADi cyc':>12}{'ratio':>7}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.law:<14}{r.numeric:<9}{r.cycles:>9}{r.us:>9.1f}{r.flash:>9}{r.ram:>7}"
                     f"{r.casadi_cycles:>12}{r.ratio:>7.2f}")
    return "\n".join(lines)


def run(args) -> int:
    import json
    from pathlib import Path

    if args.loop or args.sim or args.robust:
        for flag in ("attitude", "profile"):
            if getattr(args, flag):
                from quadgen.errors import ConfigError
                raise ConfigError(f"--{flag} is an option of the chip benchmark: use it without --loop, --sim or --robust")
        return run_other(args)

    from quadgen.bench.chip import bench
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config

    cfg = load_config(args.params)
    names = selected_laws(args.law)
    numerics = ["float", "fixed"] if args.numeric == "all" else [args.numeric]
    step = "attitude" if args.attitude else "step"
    rows = bench([build_law(n, cfg) for n in names], numerics, Path(args.out), step, profile=args.profile)
    if args.json:
        print(json.dumps([r.as_json() for r in rows], indent=2))
    else:
        what = "attitude step (qg_attitude_step)" if args.attitude else "full-cascade step (qg_law_step)"
        print(f"cycles per {what}, ATmega2560 @ 16 MHz in simavr, avr-gcc -Os; "
              "mean of 8 envelope points; ratio = cycles / CasADi's own generated C of the same step")
        print(format_rows(rows))
        if args.profile:
            from quadgen.bench.chipprofile import format_classes
            print("\nwhere quadgen's cycles go (per step, simavr's cycles per instruction by class):")
            print(format_classes([(f"{r.law} {r.numeric}", r.cycles, r.classes) for r in rows]))
    return 0


def run_other(args) -> int:
    import json


    if args.sim:
        from quadgen.bench import sim as simbench
        result = simbench.run(repeats=args.repeats)
        print(json.dumps(result, indent=2) if args.json else simbench.format_report(result))
        return 0
    if args.loop:
        from quadgen.bench.loop import format_loop_rows, loop_rows
        laws = selected_laws(args.law)
        numerics = ("float", "fixed") if args.numeric == "all" else (args.numeric,)
        rows = loop_rows(laws, numerics, args.seconds, mode=args.mode, params=args.params)
        print(json.dumps(rows, indent=2) if args.json else format_loop_rows(rows, args.seconds))
        return 0
    from quadgen.bench import robustness
    sections, tables = robustness.run(runs=args.runs)
    if args.json:
        print(json.dumps([{"check": c.name, "tried": c.tried, "held": c.held, "lost": c.lost, "notes": c.notes}
                          for c in sections], indent=2))
    else:
        print(robustness.format_report(sections, tables))
    return 0
