"""PIL loop budget: `python bench/bench_pil.py [--seconds S] [--law L] [--numeric N] [--json]`
(the same as `quadgen bench --loop`; see quadgen.bench.loop)."""
import argparse
import json
import sys

from quadgen.commands._common import law_metavar, law_spec, selected_laws
from quadgen.bench.loop import format_loop_rows, loop_rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--law", type=law_spec(True), metavar=law_metavar(), default="all")
    ap.add_argument("--numeric", choices=("float", "fixed", "all"), default="all")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    laws = selected_laws(args.law)
    numerics = ("float", "fixed") if args.numeric == "all" else (args.numeric,)
    rows = loop_rows(laws, numerics, args.seconds)
    print(json.dumps(rows, indent=2) if args.json else format_loop_rows(rows, args.seconds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
