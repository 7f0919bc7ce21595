"""Where quadgen keeps what it builds once and reuses (toolchain objects, the PIL harness, firmware
built without an output folder): $XDG_CACHE_HOME/quadgen, by default ~/.cache/quadgen."""
from __future__ import annotations

import os
from pathlib import Path


def user_cache() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quadgen"
