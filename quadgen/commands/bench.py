"""`quadgen bench`: cycles per law step on the ATmega2560 (simavr), generated C vs CasADi's own C."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("bench", help="cycles per law step on the ATmega2560 in simavr, vs CasADi's generated C",
                       description="Compile each law's generated C (float, fixed) and CasADi's own "
                                   "Function.generate C with avr-gcc -Os, run them in simavr and count cycles.")
    p.add_argument("--law", choices=("backstepping", "fl-lqi", "smc", "all"), default="all")
    p.add_argument("--numeric", choices=("float", "fixed", "all"), default="all")
    p.add_argument("--params", metavar="FILE", help="TOML configuration (default: the bundled OS4 quadrotor)")
    p.add_argument("--out", metavar="DIR", default="runs/bench", help="work folder (default: runs/bench)")
    p.add_argument("--json", action="store_true", help="print the rows as a JSON list")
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

    from quadgen.codegen.chipbench import bench
    from quadgen.codegen.laws import LAWS, build_law
    from quadgen.codegen.params import load_config

    cfg = load_config(args.params)
    names = LAWS if args.law == "all" else (args.law,)
    numerics = ["float", "fixed"] if args.numeric == "all" else [args.numeric]
    rows = bench([build_law(n, cfg) for n in names], numerics, Path(args.out))
    if args.json:
        print(json.dumps([r.as_json() for r in rows], indent=2))
    else:
        print("cycles per full-cascade step (qg_law_step), ATmega2560 @ 16 MHz in simavr, avr-gcc -Os; "
              "mean of 8 envelope points; ratio = cycles / CasADi's own generated C")
        print(format_rows(rows))
    return 0
