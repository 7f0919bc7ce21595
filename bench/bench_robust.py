"""Benchmark: the Monte Carlo sweep's throughput (run on demand).

    python bench/bench_robust.py [RUNS] [--workers W] [--wind MPS] [--noise] [--out DIR]

RUNS draws (default 1000) of each registered law on the 60 s seed scenario, on a fresh output
folder (nothing resumed), through the same code as `quadgen robust`. Prints the wall time, runs/s
and the ratio to the target: 1,000 runs of all three laws in under 5 minutes on 2 cores.
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

from quadgen.codegen.laws import registry

from quadgen.codegen import robust
from quadgen.codegen.robust.report import format_table

TARGET_S, TARGET_RUNS = 300.0, 3000  # 1,000 runs x 3 laws in 5 minutes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="?", type=int, default=1000)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--wind", type=float, default=0.0)
    p.add_argument("--noise", action="store_true")
    p.add_argument("--mismatch", type=float, default=0.2)
    p.add_argument("--out", help="output folder (default: a fresh temporary one)")
    args = p.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_robust_"))
    if (out / robust.RUNS_FILE).exists():
        raise SystemExit(f"{out / robust.RUNS_FILE} exists: the benchmark needs a fresh folder")
    settings = robust.make_settings(mismatch=args.mismatch, wind=args.wind, noise=args.noise)
    start = time.perf_counter()
    summary = robust.sweep(settings, registry.LAWS, args.runs, out, workers=args.workers)
    wall = time.perf_counter() - start
    flown = args.runs * len(registry.LAWS)
    rate = flown / wall
    projected = TARGET_RUNS / rate
    print(format_table(summary))
    print(f"\n{flown} runs ({args.runs} x {len(registry.LAWS)} laws, 60 s seed flights at 1 kHz control, RK4 at "
          f"100 us) on {args.workers} workers ({os.cpu_count()} cores): wall {wall:.1f} s, {rate:.2f} runs/s "
          f"(includes the law builds and the reports)")
    print(f"target: {TARGET_RUNS} runs in {TARGET_S:.0f} s; projected {projected:.0f} s for {TARGET_RUNS} runs = "
          f"{projected / TARGET_S:.2f} x the target ({'met' if projected <= TARGET_S else 'missed'})")
    print(f"outputs in {out}/")


if __name__ == "__main__":
    main()
