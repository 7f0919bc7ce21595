"""Firmware platforms (hand-written C copied into every generated sketch) and their build-time helpers."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from quadgen.errors import ToolchainError

MAVLINK_DIR = "mavlink"
# The loop rate the MEGA firmware holds with every law in both back ends (highest rate with zero
# overruns over 10 s in PIL, docs/pil.md): bench mode's default.
FIRMWARE_RATE_HZ = 250.0
# Flight mode ([firmware] mode = "flight": the full cascade every tick on host position): the rate
# the firmware holds per numeric back end with the seed scenario's host traffic (PIL, docs/pil.md).
FLIGHT_RATE_HZ = {"fixed": 640.0, "float": 160.0}


def default_rate(mode: str, numeric: str) -> float:
    """The firmware loop rate when none is given: the one place that decides it (build, flash,
    pil and the benchmarks ask here)."""
    return FLIGHT_RATE_HZ[numeric] if mode == "flight" else FIRMWARE_RATE_HZ


def default_rates_text() -> str:
    """The defaults in words, for the commands' --ctrl-rate help."""
    return (f"{FIRMWARE_RATE_HZ:g} Hz in bench mode, in flight mode "
            + ", ".join(f"{r:g} Hz {n}" for n, r in FLIGHT_RATE_HZ.items()))
# The pitch/roll test rig's hard stops (degrees either way): the PIL bench's, and the largest step
# `quadgen experiment` and `quadgen pil` command.
BENCH_TRAVEL_DEG = 45.0
# The steepest ground a PIL vehicle stands on before take-off (`quadgen pil --ground-slope`).
GROUND_SLOPE_MAX_DEG = 30.0
# The firmware's STATUSTEXTs of its start-up rate check (qg_schedule.c's t_rate, t_rate_busy): the
# refusal (fault 128), and its second window repeating for a busy background; host tools name the
# cause when the board will not arm.
RATE_REFUSED_TEXT = "FAULT loop rate refused"
RATE_BUSY_TEXT = "rate check: background busy (link?), repeating"
# qg_schedule.c's t_mount: at rest the accelerometer (turned by [imu] rotation) does not read
# gravity down the body z axis; the board never calibrates, so never arms
MOUNT_TEXT = "imu mount: gravity not down, check [imu] rotation"
# qg_schedule.c's t_who_unknown, with the WHO_AM_I byte read: not one of the MPU family the
# driver knows (qg_imu_family); the board never arms
WHO_UNKNOWN_TEXT = "imu WHO_AM_I 0x{:02X} unknown: not MPU-6050/6500/92x0"


def platform_default(name: str) -> float:
    """The default of a `#define NAME value` in the MEGA platform's qg_platform_config.h (a number;
    an integer suffix such as UL allowed): for host code that waits on the firmware."""
    from importlib import resources
    text = (resources.files("quadgen.firmware.arduino_mega") / "qg_platform_config.h").read_text()
    m = re.search(rf"^#define {re.escape(name)} ([0-9.]+)[uUlLfF]*\b", text, re.M)
    if m is None:
        raise ToolchainError(f"{name} is not defined with a number in qg_platform_config.h: "
                             "the firmware platform is incomplete, reinstall quadgen")
    return float(m.group(1))


def mavlink_xml() -> Path:
    """pymavlink's bundled common.xml (MAVLink v2 message definitions)."""
    try:
        import pymavlink
    except ImportError:
        raise ToolchainError("pymavlink is not installed: pip install pymavlink") from None
    root = Path(pymavlink.__file__).parent
    for rel in ("dialects/v20/common.xml", "message_definitions/v1.0/common.xml"):
        if (root / rel).exists():
            return root / rel
    raise ToolchainError(f"pymavlink at {root} has no bundled common.xml: reinstall pymavlink")


def _run_mavgen(out: Path) -> Path:
    cmd = [sys.executable, "-m", "pymavlink.tools.mavgen", "--lang=C", "--wire-protocol=2.0",
           f"--output={out}", str(mavlink_xml())]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or not (out / "common" / "mavlink.h").exists():
        raise ToolchainError(f"mavgen failed: {' '.join(cmd)}\n{(done.stderr or done.stdout).strip()[-2000:]}")
    return out


def _mavgen_key() -> str:
    """What mavgen's output depends on: the message definitions beside common.xml (it includes
    others from that folder) and pymavlink's generator (its Python and the C library it copies)."""
    import hashlib
    xml = mavlink_xml()
    generator = xml.parents[2] / "generator"
    h = hashlib.sha256(b"C 2.0\0")
    for path in sorted([*xml.parent.glob("*.xml"), *generator.glob("*.py"), *(generator / "C").rglob("*")]):
        if path.is_file():
            h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:24]


def generate_mavlink(out: Path) -> Path:
    """pymavlink's mavgen (C, wire protocol 2.0) into `out`; returns `out`. Never committed. The
    output is generated once per version of its inputs (about 1 s of mavgen) into the user cache
    and copied from there; QUADGEN_OBJ_CACHE=off runs mavgen every time."""
    import os
    import shutil
    import tempfile
    out = Path(out)
    if (out / "common" / "mavlink.h").exists():
        return out
    if os.environ.get("QUADGEN_OBJ_CACHE", "") == "off":
        return _run_mavgen(out)
    from quadgen.cache import user_cache
    cached = user_cache() / "mavlink" / _mavgen_key()
    if not (cached / "common" / "mavlink.h").exists():
        cached.parent.mkdir(parents=True, exist_ok=True)
        fresh = Path(tempfile.mkdtemp(dir=cached.parent))
        try:
            _run_mavgen(fresh)
            try:
                fresh.rename(cached)      # whole or not at all; a concurrent build may have won
            except OSError:
                pass
        finally:
            shutil.rmtree(fresh, ignore_errors=True)
    shutil.copytree(cached, out, dirs_exist_ok=True)
    return out


def prepare_sketch(folder: Path) -> Path:
    """Put what the platform needs beside the copied sources: the generated MAVLink headers."""
    return generate_mavlink(Path(folder) / MAVLINK_DIR)
