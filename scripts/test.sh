#!/usr/bin/env bash
# The test suite in the virtual environment made by scripts/setup.sh, on every core (pytest-xdist).
#   bash scripts/test.sh           the whole suite (unit, proofs, emitter, SIL, PIL in simavr, host end-to-end)
#   bash scripts/test.sh --quick   the quick tier for the inner loop: everything not marked slow
# Other arguments go to pytest (e.g. -n 0 to run in one process, -k NAME to pick tests).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"
args=()
for a in "$@"; do
    if [ "$a" = "--quick" ]; then args+=(-m "not slow"); else args+=("$a"); fi
done
# --dist loadgroup with tests/conftest.py: a module per worker unless its tests name their own groups,
# longest first (--no-loadscope-reorder keeps that order)
exec python -m pytest -q -p no:cacheprovider -n auto --dist loadgroup --no-loadscope-reorder "${args[@]}"
