"""Chip benchmark: `python bench/bench_chip.py [--json] [--law L] [--numeric N]` is `quadgen bench`."""
import sys

from quadgen.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
