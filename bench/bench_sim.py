"""Benchmark: the simulator's speed (run on demand: python bench/bench_sim.py [repeats])."""
import json
import sys

from quadgen.bench import sim as simbench

if __name__ == "__main__":
    result = simbench.run(repeats=int(sys.argv[1]) if len(sys.argv) > 1 else 5)
    print(simbench.format_report(result))
    if "--json" in sys.argv:
        print(json.dumps(result, indent=2))
