#!/usr/bin/env bash
# quadgen set-up: installs what is missing (Debian packages, a virtual environment with the
# Python package and its test extras), then runs the main job: `quadgen build --law smc`.
# Idempotent: a second run installs nothing and rebuilds the sketch. `--no-run` skips the build.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBIAN_PACKAGES="gcc g++ make gcc-avr avr-libc binutils-avr avrdude simavr libsimavr-dev arduino-core-avr arduino-builder cppcheck"
python3 -c "import ensurepip, venv" 2>/dev/null || DEBIAN_PACKAGES="$DEBIAN_PACKAGES python3-venv"

missing=""
for pkg in $DEBIAN_PACKAGES; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    echo "setup: installing Debian packages:$missing"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
    echo "setup: creating .venv"
    python3 -m venv .venv
fi
log=.venv/pip-install.log
if ! { .venv/bin/python -m pip install --disable-pip-version-check --upgrade pip &&
       .venv/bin/python -m pip install --disable-pip-version-check -e ".[test,dask]"; } >"$log" 2>&1; then
    tail -n 30 "$log"; echo "setup: pip install failed (full log: $log)"; exit 1
fi
echo "setup: quadgen $(.venv/bin/quadgen --version | cut -d' ' -f2) installed in .venv (activate: source .venv/bin/activate)"

if [ "${1:-}" != "--no-run" ]; then
    .venv/bin/quadgen build --law smc
fi
