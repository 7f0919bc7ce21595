"""What the fixed-point error bounds cost on the chip: `python bench/bench_fixed_floor.py [--law L]`.

Cycles of one full-cascade `qg_law_step` (simavr, as `quadgen bench --numeric fixed`) with the
analysis as shipped (every bound under 0.5 % of its output's full scale), with the rotor commands'
bounds (w2_1..w2_4, command and memory_next: the ones at the budget) left free, and with no bound
at all (every product 16 x 16, nothing raised, int16 signals wherever the estimate gains). The
last column is the floor of the datapath: what no precision work can go below (the figures:
docs/performance.md). Not a test: the bounds that are left free here are required by the shipped
build.

`--profile` also prints, for each case, where those cycles go (codegen.chipprofile: simavr's
cycles per instruction by class), and the cycles left without the compiler's stack-frame traffic
(spills and saved registers): what even a perfect register allocation could not go below.
`--json` prints the rows instead ({law, case, cycles, classes}), the input of bench/report.py.
"""
import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadgen.bench import chip as chipbench, chipprofile
from quadgen.codegen.emit.fixed import backend as cfixed
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.model.params import load_config

_SHIPPED = cfixed.output_full_scale


def _free(names: set[str] | None):
    """output_full_scale with the named outputs' full scale (all if None) made huge: their bounds
    then never ask for more precision."""
    def full_scale(law):
        command, memory = (np.array(v, float) for v in _SHIPPED(law))
        for vec, labels in ((command, law.command_names), (memory, law.memory_names)):
            for i, n in enumerate(labels):
                if names is None or n in names:
                    vec[i] *= 1e9
        return command, memory
    return full_scale


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", choices=(*LAWS, "all"), default="all")
    ap.add_argument("--profile", action="store_true", help="also the cycles by instruction class")
    ap.add_argument("--json", action="store_true", help="the rows as a JSON list on stdout")
    args = ap.parse_args(argv)
    say = (lambda *a, **k: None) if args.json else print
    cfg = load_config()
    cases = (("shipped", None, False), ("w2 free", {"w2_1", "w2_2", "w2_3", "w2_4"}, True), ("no bound", None, True))
    say(f"{'law':<14}" + "".join(f"{c:>14}" for c, _, _ in cases))
    profiles, rows = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name in LAWS if args.law == "all" else (args.law,):
            law, row = build_law(name, cfg), []
            for label, names, free in cases:
                cfixed.output_full_scale = _free(names) if free else _SHIPPED
                work = Path(tmp) / name / label.replace(" ", "_")
                try:
                    classes = None
                    if args.profile:
                        cycles, classes = chipprofile.profile(law, "fixed", work)
                        profiles.append((f"{name}, {label}", cycles, classes))
                    else:
                        cycles, _ = chipbench.generated(law, "fixed", work)
                finally:
                    cfixed.output_full_scale = _SHIPPED
                row.append(cycles)
                rows.append({"law": name, "case": label, "cycles": cycles, "classes": classes})
            say(f"{name:<14}" + "".join(f"{c:>14,}" for c in row), flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))
    elif profiles:
        print()
        print(chipprofile.format_classes(profiles))
    return 0


if __name__ == "__main__":
    sys.exit(main())
