#!/usr/bin/env bash
# The whole test suite (unit, proofs, emitter, SIL, PIL in simavr, host end-to-end), in the
# virtual environment made by scripts/setup.sh. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"
exec python -m pytest -q -p no:cacheprovider "$@"
