"""PIL loop budget: `python bench/bench_pil.py [--seconds S] [--law L] [--numeric N]`.

For each law and numeric back end, the highest inner-loop rate (of 500, 400, 250, 200 Hz) the
firmware holds with zero overruns over S simulated seconds armed on the bench (a rate the
start-up check refuses counts as not held), and the loop budget per part at that rate: the
longest time per part (firmware counters) and the mean cycles per tick (harness profiler).
Library calls: quadgen.pil.driver.highest_rate_held / loop_budget (for `quadgen bench`)."""
import argparse
import json
import sys
import tempfile
from pathlib import Path

from quadgen.pil.driver import PARTS, highest_rate_held


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--law", choices=("backstepping", "fl-lqi", "smc", "all"), default="all")
    ap.add_argument("--numeric", choices=("float", "fixed", "all"), default="all")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    laws = ("backstepping", "fl-lqi", "smc") if args.law == "all" else (args.law,)
    numerics = ("float", "fixed") if args.numeric == "all" else (args.numeric,)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for law in laws:
            for numeric in numerics:
                rate, tried = highest_rate_held(law, numeric, rates=(500, 400, 250, 200), seconds=args.seconds,
                                                out=Path(tmp) / f"{law}_{numeric}")
                held = tried[-1] if rate else None
                rows.append({"law": law, "numeric": numeric, "rate_hz": rate,
                             "refused": [b.rate_hz for b in tried if b.refused],
                             "max_cycles": held.max_cycles if held else {},
                             "mean_cycles": held.mean_cycles if held else {}})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    head = f"{'law':<13}{'numeric':<8}{'held Hz':>8}  " + "".join(f"{p:>8}" for p in PARTS) + "   mean/tick imu est law mix tlm idle"
    print(head)
    print("-" * len(head))
    for r in rows:
        mx = "".join(f"{r['max_cycles'].get(p, float('nan')):>8.0f}" for p in PARTS)
        mean = " ".join(f"{r['mean_cycles'].get(k, float('nan')):.0f}" for k in ("imu", "est", "law", "mix", "tlm", "idle"))
        print(f"{r['law']:<13}{r['numeric']:<8}{(r['rate_hz'] or 0):>8.0f}  {mx}   {mean}")
    print(f"(max cycles per part over {args.seconds:g} s armed; 16 cycles = 1 us; refused rates: "
          + "; ".join(f"{r['law']}/{r['numeric']}: {r['refused']}" for r in rows) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
